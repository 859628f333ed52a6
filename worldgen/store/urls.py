"""Store URLs as they may be shown: in errors, logs and reports, never with a password.

``redact("redis://app:s3cret@cache:6379/0?password=s3cret")`` is
``"redis://app:***@cache:6379/0?password=***"``: the user name, host, port, database and other
query parameters stay (they say which server is meant); the password goes wherever redis-py
would read one (the userinfo, a ``password`` query parameter).
"""

from __future__ import annotations

import re
import urllib.parse

MASK = "***"
"""What stands in for a password."""
_PASSWORD_PARAMETER = re.compile(r"([?&;]password=)[^&;#]*", re.IGNORECASE)
"""A ``password`` query parameter (redis-py reads it as the password)."""


def redact(url: str) -> str:
    """``url`` with any password replaced by ``MASK``; a URL that cannot be parsed is
    replaced whole (it might be all secret)."""
    try:
        parts = urllib.parse.urlsplit(url)
    except ValueError:
        return MASK
    authority = f"{parts.scheme}://{parts.netloc}"
    if parts.password is not None:
        if not url.startswith(authority):
            return MASK
        userinfo, _, host = parts.netloc.rpartition("@")
        user = userinfo.partition(":")[0]
        url = f"{parts.scheme}://{user}:{MASK}@{host}{url[len(authority) :]}"
    return _PASSWORD_PARAMETER.sub(rf"\g<1>{MASK}", url)


def scrub(text: str, url: str) -> str:
    """``text`` (say, a client library's error message) with each password of ``url``, as
    written and percent-decoded, replaced by ``MASK``."""
    for secret in sorted(_passwords(url), key=len, reverse=True):
        text = text.replace(secret, MASK)
    return text


def _passwords(url: str) -> set[str]:
    try:
        parts = urllib.parse.urlsplit(url)
        found = [parts.password or ""]
    except ValueError:
        return {url}
    found += [value for name, value in urllib.parse.parse_qsl(parts.query) if name == "password"]
    return {form for secret in found if secret for form in (secret, urllib.parse.unquote(secret))}
