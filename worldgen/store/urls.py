"""Store DSNs as they may be shown: in errors, logs and reports, never with a password.

Three spellings of a connection string carry one, and :func:`redact` masks each:

============================================  ==============================================
written                                        shown
============================================  ==============================================
``redis://app:s3cret@cache:6379/0``            ``redis://app:***@cache:6379/0``
``redis://cache/0?password=s3cret&db=1``       ``redis://cache/0?password=***&db=1``
``host=db password='s3 \\'x' dbname=w``        ``host=db password=*** dbname=w``
============================================  ==============================================

The user name, host, port, database and other parameters stay (they say which server is
meant); the password goes wherever a client would read one: a URL's userinfo, a ``password``
(or ``sslpassword``) query parameter, or a libpq ``keyword=value`` pair, its value quoted
(``'...'`` with ``\\'`` and ``\\\\`` escapes) or not. A URL that cannot be parsed, or whose
userinfo is ambiguous (an ``@`` after its authority), is replaced whole: it might be all secret.
"""

from __future__ import annotations

import re
import urllib.parse

MASK = "***"
"""What stands in for a password."""
_PASSWORD_PARAMETER = re.compile(r"([?&;](?:ssl)?password=)[^&;#]*", re.IGNORECASE)
"""A ``password`` query parameter (redis-py and libpq read it as the password)."""
_URL = re.compile(r"^[A-Za-z][A-Za-z0-9+.-]*://")
"""A DSN that is a URL (``scheme://``); anything else is read as libpq ``keyword=value``."""
_KEYWORD_PASSWORD = re.compile(
    r"(?P<keyword>(?<![\w.-])(?:ssl)?password\s*=\s*)"
    r"(?P<value>'(?:\\.|[^'\\])*(?:'|\\?$)|(?:\\.|[^\s'\\])(?:\\.|[^\s\\])*\\?)",
    re.IGNORECASE | re.DOTALL,
)
"""A libpq ``password = value`` pair: the value quoted (up to the closing quote, or the end of
an unterminated one) or bare (up to white space); a backslash escapes the next character in
both, as libpq reads them."""
_ESCAPE = re.compile(r"\\(.)", re.DOTALL)


def redact(dsn: str) -> str:
    """``dsn`` with any password replaced by ``MASK`` (see the module docstring)."""
    if _URL.match(dsn):
        return _redact_url(dsn)
    return _KEYWORD_PASSWORD.sub(lambda found: found["keyword"] + MASK, dsn)


def _redact_url(url: str) -> str:
    try:
        parts = urllib.parse.urlsplit(url)
    except ValueError:
        return MASK
    authority = f"{parts.scheme}://{parts.netloc}"
    if not url.startswith(authority) or "@" in url[len(authority) :]:
        return MASK  # userinfo split by a raw '/', '?' or '#': where the password ends is unclear
    if parts.password is not None:
        userinfo, _, host = parts.netloc.rpartition("@")
        user = userinfo.partition(":")[0]
        url = f"{parts.scheme}://{user}:{MASK}@{host}{url[len(authority) :]}"
    return _PASSWORD_PARAMETER.sub(rf"\g<1>{MASK}", url)


def scrub(text: str, dsn: str) -> str:
    """``text`` (say, a client library's error message) with each password of ``dsn``, as
    written and as the client reads it (percent-decoded, unquoted), replaced by ``MASK``."""
    for secret in sorted(_passwords(dsn), key=len, reverse=True):
        text = text.replace(secret, MASK)
    return text


def _passwords(dsn: str) -> set[str]:
    if not _URL.match(dsn):
        return {form for found in _KEYWORD_PASSWORD.finditer(dsn) for form in _forms(found)}
    try:
        parts = urllib.parse.urlsplit(dsn)
        found = [parts.password or ""]
    except ValueError:
        return {dsn}
    found += [
        value
        for name, value in urllib.parse.parse_qsl(parts.query)
        if name.lower() in ("password", "sslpassword")
    ]
    return {form for secret in found if secret for form in (secret, urllib.parse.unquote(secret))}


def _forms(found: re.Match[str]) -> set[str]:
    """A libpq value as written, without its quotes, and with its escapes read."""
    written = found["value"]
    bare = written[1:].removesuffix("'") if written.startswith("'") else written
    return {form for form in (written, bare, _ESCAPE.sub(r"\1", bare)) if form}
