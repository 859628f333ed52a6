"""numba's on-disk kernel cache: where it lives, and how processes share it without harm.

Where
-----
numba's cache (``cache=True``) is keyed by the source file that defines a kernel, so a kernel
whose callee in *another* module changed would load stale machine code. Unless
``NUMBA_CACHE_DIR`` is set (the Docker image sets it and fills it at build time), the cache lives
in ``$XDG_CACHE_HOME/worldgen/numba/<digest of every source file>-<digest of their location>``:
any change to any module starts from an empty directory, and two installs of one version (which
share no entry: numba keys entries by the source's path) never fight over one journal. Old
directories are left for the user to delete.

Why a guard
-----------
numba's cache is not safe for concurrent writers (numba issues 4807 and 10128). A gufunc is
two entries, the kernel and its wrapper, and the wrapper calls the kernel by a symbol name that
carries a per-process counter: two processes compiling one gufunc at once into one directory
can leave a wrapper naming a symbol that the kernel entry beside it does not define, and its
first call jumps to address 0. Two writers can also overwrite each other's index. And numba
loads whatever it finds: a truncated or garbled entry is unpickled and linked. Two
``worldgen serve`` workers warming up on a cold cache did exactly this, and every worker started
after them died as it loaded its kernels.

The rules
---------
1. **One writer at a time, and no one compiles what another wrote.** A process writes to the
   cache only while it holds the cache's lock file (``.lock``, an exclusive ``flock``), and it
   holds it from before it looks an entry up until after it saved what it compiled: every
   compilation of numba (one acquisition of numba's compiler lock, through its ``numba:
   compiler_lock`` event) in a process that may write is such a section, and so is a whole
   :func:`worldgen.warmup`. A second process wanting the same kernel waits, then loads it.
2. **A journal of what was written.** After each save the writer appends the size and SHA-256
   of every new or changed file to ``journal`` (one JSON line each, after a header naming the
   numba, llvmlite and Python versions and the machine code target), and a ``sealed`` line
   naming the warm-up's tasks once a warm-up has run them all.
3. **Nothing unverified is loaded.** Before its first load a process checks the directory
   against the journal, under the lock. A file the journal does not list, or whose size or
   digest differs, or a listed file that is missing, condemns its *group*: a kernel's index,
   data and gufunc-wrapper files, which must come from one compile. Condemned groups are
   deleted on the spot (everything, if the header differs), and compiled again when needed.
4. **A sealed cache is read without locks.** When the journal is sealed for every registered
   warm-up task and nothing is condemned, the process only reads (loads need no lock, saves of
   kernels compiled outside the warm-up are dropped): the many workers of a server start in
   parallel. Otherwise the process may write, section by section (rule 1).

A process killed while it writes leaves files that are complete or absent (numba writes to a
temporary name and renames) and a journal that is not sealed: the next process keeps what the
journal vouches for and compiles the rest. Only files of this package's kernels (the
sub-directories numba uses for this package's source directories) are checked or deleted: a
``NUMBA_CACHE_DIR`` shared with other programs keeps their entries.

The guard hooks numba's ``Cache.load_overload`` and ``Cache.save_overload``, the two methods
through which every dispatcher, ufunc and gufunc wrapper reads and writes the cache, and
listens to numba's compiler-lock event.
"""

from __future__ import annotations

import contextlib
import dataclasses
import enum
import fcntl
import functools
import hashlib
import importlib.metadata
import json
import logging
import os
import pathlib
import re
import sys
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from typing import Any

import numba
from numba.core import caching
from numba.core import event as numba_event
from numba.core.compiler_lock import global_compiler_lock

from worldgen import _warmup

log = logging.getLogger("worldgen.kernels")

PACKAGE_ROOT = pathlib.Path(__file__).resolve().parent
DIGEST_CHARS = 16
"""Hex digits of the source digest in the directory name (64 bits: collisions are not a
concern between versions of one package)."""
PLACE_CHARS = 8
"""Hex digits of the digest of the package's location in the directory name."""
JOURNAL_FORMAT = 1
"""Version of the journal's layout; a journal of another version is treated as absent."""
LOCK_NAME = ".lock"
JOURNAL_NAME = "journal"
HASH_CHUNK_BYTES = 1 << 20

_ENTRY_NAME = re.compile(r"^(?:guf-)?(?P<base>.+\.py\d+)\.(?:\d+\.nbc|nbi)$")
"""numba's file names: ``<module>.<function>-<line>.py311.nbi`` (the index) and
``....py311.<n>.nbc`` (one compiled signature each); a gufunc's wrapper adds ``guf-``."""


def source_digest(root: pathlib.Path = PACKAGE_ROOT) -> str:
    """SHA-256 (first ``DIGEST_CHARS`` hex digits) of every ``*.py`` under ``root``: their
    paths relative to ``root`` and their bytes, in sorted order."""
    digest = hashlib.sha256()
    for path in sorted(root.rglob("*.py")):
        digest.update(path.relative_to(root).as_posix().encode() + b"\0")
        digest.update(path.read_bytes() + b"\0")
    return digest.hexdigest()[:DIGEST_CHARS]


def cache_key(root: pathlib.Path = PACKAGE_ROOT) -> str:
    """The name of the cache directory of the package at ``root``: its :func:`source_digest`
    and a digest of where it is. numba names an entry's sub-directory by its source's path, so
    two installs of one version (a virtual environment and another, a checkout and a wheel)
    share no entry; in one directory each would take the other's journal records for foreign
    files and delete them, and every start of either compiled everything again."""
    place = hashlib.sha256(str(root.resolve()).encode()).hexdigest()[:PLACE_CHARS]
    return f"{source_digest(root)}-{place}"


def cache_dir(environ: os._Environ[str] | dict[str, str] = os.environ) -> pathlib.Path:
    """The directory for this source and install: under ``XDG_CACHE_HOME`` (default
    ``~/.cache``)."""
    base = environ.get("XDG_CACHE_HOME") or str(pathlib.Path.home() / ".cache")
    return pathlib.Path(base) / "worldgen" / "numba" / cache_key()


def select() -> None:
    """Point numba's cache at :func:`cache_dir` unless ``NUMBA_CACHE_DIR`` names one already.

    Runs when this module is imported, which the package's ``__init__`` does before any kernel
    is defined (numba picks a kernel's cache location when it is decorated). The variable is
    exported too, so worker processes and numba's own config reloads see the same directory.
    """
    if os.environ.get("NUMBA_CACHE_DIR"):
        return
    directory = str(cache_dir())
    os.environ["NUMBA_CACHE_DIR"] = directory
    numba.config.CACHE_DIR = directory  # type: ignore[attr-defined]  # read at decoration


def group_of(relative: str) -> str:
    """The entry group of a file (``subdir/name`` relative to the cache directory): files of one
    kernel, its gufunc wrapper included, share it; any other file is a group of its own."""
    folder, _, name = relative.rpartition("/")
    match = _ENTRY_NAME.match(name)
    return f"{folder}/{match['base']}" if match else relative


def file_digest(path: pathlib.Path) -> str:
    """SHA-256 of a file's bytes, hex."""
    digest = hashlib.sha256()
    with path.open("rb") as stream:
        while block := stream.read(HASH_CHUNK_BYTES):
            digest.update(block)
    return digest.hexdigest()


@functools.cache
def machine_header() -> dict[str, Any]:
    """What compiled code depends on besides the source: numba, llvmlite, Python and the
    target (triple, CPU name and features, as numba keys its entries). Computed once (with
    :data:`guard`'s sections suspended: numba may take its compiler lock to make the target)."""
    from numba.core.registry import cpu_target

    triple, cpu, features = cpu_target.target_context.codegen().magic_tuple()
    return {
        "format": JOURNAL_FORMAT,
        "numba": numba.__version__,
        "llvmlite": importlib.metadata.version("llvmlite"),
        "python": list(sys.version_info[:3]),
        "target": [triple, cpu, features],
    }


def task_names(tasks: Sequence[Callable[[], None]]) -> frozenset[str]:
    """The names a seal lists for warm-up tasks (module and qualified name)."""
    return frozenset(f"{task.__module__}.{task.__qualname__}" for task in tasks)


@dataclasses.dataclass(frozen=True)
class Record:
    """A file as the journal lists it."""

    size: int
    sha256: str


@dataclasses.dataclass
class Verdict:
    """The directory checked against its journal."""

    header_matches: bool
    sealed_tasks: frozenset[str]
    """The warm-up tasks the journal is sealed for (empty: not sealed)."""
    condemned: set[str]
    """Groups with a file that is unlisted, changed or missing."""
    sound: dict[str, Record]
    """Files whose size and digest are as listed (their groups intact)."""

    @property
    def intact(self) -> bool:
        """Every file present may be loaded (all written by one writer at a time, none
        damaged)."""
        return self.header_matches and not self.condemned

    def complete_for(self, names: frozenset[str]) -> bool:
        """Intact, and sealed by a warm-up that ran at least these tasks."""
        return self.intact and names <= self.sealed_tasks


class Journal:
    """The append-only list of what the writers put in the cache (see the module docstring)."""

    def __init__(self, root: pathlib.Path) -> None:
        self.path = root / JOURNAL_NAME

    def read(self) -> tuple[dict[str, Any] | None, dict[str, Record], frozenset[str]]:
        """(header, files, the tasks of the last seal: empty if files were added after it). A
        line cut short by a killed writer ends the journal."""
        try:
            lines = self.path.read_bytes().split(b"\n")
        except FileNotFoundError:
            return None, {}, frozenset()
        header: dict[str, Any] | None = None
        files: dict[str, Record] = {}
        sealed: frozenset[str] = frozenset()
        for number, line in enumerate(lines):
            try:
                item = json.loads(line)
            except ValueError:
                break
            if number == 0:
                header = item
            elif "sealed" in item:
                sealed = frozenset(item["sealed"])
            else:
                files[item["file"]] = Record(item["size"], item["sha256"])
                sealed = frozenset()
        return header, files, sealed

    def rewrite(self, header: dict[str, Any], files: dict[str, Record]) -> None:
        """Start the journal anew with ``files`` (written to a temporary name, then renamed)."""
        lines = [json.dumps(header, sort_keys=True)]
        lines += [_record_line(name, record) for name, record in sorted(files.items())]
        temporary = self.path.with_name(f"{JOURNAL_NAME}.tmp.{os.getpid()}")
        temporary.write_text("\n".join(lines) + "\n")
        os.replace(temporary, self.path)

    def append(self, files: dict[str, Record]) -> None:
        """Add the records of new or changed files, each line in one write."""
        self._append([_record_line(name, record) for name, record in sorted(files.items())])

    def seal(self, names: frozenset[str]) -> None:
        """Mark the cache complete for the warm-up tasks ``names``: they all ran, and every
        kernel they compiled is listed above."""
        self._append([json.dumps({"sealed": sorted(names)})])

    def _append(self, lines: list[str]) -> None:
        descriptor = os.open(self.path, os.O_WRONLY | os.O_APPEND)
        try:
            for line in lines:
                os.write(descriptor, (line + "\n").encode())
            os.fsync(descriptor)
        finally:
            os.close(descriptor)


def _record_line(name: str, record: Record) -> str:
    return json.dumps({"file": name, "size": record.size, "sha256": record.sha256})


class ProcessLock:
    """The cache's lock file, held exclusively by this process while any of its threads needs
    it (counted: the threads of one process write as one writer). One descriptor per process:
    ``flock`` locks belong to the open file, so a second descriptor would wait on this
    process's own lock."""

    def __init__(self) -> None:
        self._mutex = threading.Lock()
        self._holders = 0
        self._descriptor: int | None = None

    def available(self, root: pathlib.Path) -> bool:
        """Whether the lock file can be made (the directory is writable)."""
        try:
            self._open(root)
        except OSError as error:
            log.warning("kernel cache %s has no usable lock file: %s", root, error)
            return False
        return True

    def _open(self, root: pathlib.Path) -> int:
        if self._descriptor is None:
            root.mkdir(parents=True, exist_ok=True)
            self._descriptor = os.open(root / LOCK_NAME, os.O_RDWR | os.O_CREAT, 0o644)
        return self._descriptor

    def acquire(self, root: pathlib.Path, announce: bool = True) -> float:
        """Hold the lock (blocking); the seconds spent waiting for another process. The first
        holder writes the process id into the file, for the message of those who wait (said
        when ``announce``: a warm-up or the first check, not each compilation)."""
        with self._mutex:
            started = time.monotonic()
            if self._holders == 0:
                descriptor = self._open(root)
                try:
                    fcntl.flock(descriptor, fcntl.LOCK_EX | fcntl.LOCK_NB)
                except BlockingIOError:
                    (log.info if announce else log.debug)(
                        "waiting for process %s, which is writing kernels to %s",
                        _holder(descriptor) or "?",
                        root,
                    )
                    fcntl.flock(descriptor, fcntl.LOCK_EX)
                os.ftruncate(descriptor, 0)
                os.pwrite(descriptor, str(os.getpid()).encode(), 0)
            self._holders += 1
            return time.monotonic() - started

    def release(self) -> None:
        with self._mutex:
            self._holders -= 1
            if self._holders == 0 and self._descriptor is not None:
                fcntl.flock(self._descriptor, fcntl.LOCK_UN)

    def forget(self) -> None:
        """In a forked child: the parent's descriptor and holders are not this process's."""
        self._mutex = threading.Lock()
        self._holders = 0
        self._descriptor = None


def _holder(descriptor: int) -> str:
    try:
        return os.pread(descriptor, 32, 0).decode().strip()
    except (OSError, UnicodeDecodeError):
        return ""


class Mode(enum.Enum):
    """What this process does with the cache."""

    UNCHECKED = "unchecked"  # nothing looked up yet: the first compilation checks the cache
    READ = "read"  # sealed and sound: loads without the lock, no saves
    SECTIONS = "sections"  # not sealed: each compilation holds the lock, loads and saves
    WRITE = "write"  # a warm-up holds the lock for all its tasks: loads and saves
    OFF = "off"  # the directory cannot be used: neither loads nor saves


@dataclasses.dataclass(frozen=True)
class Outcome:
    """What :meth:`KernelCache.prepare` did, for the log."""

    directory: pathlib.Path
    action: str
    """"loaded" (nothing compiled), "compiled" (from an empty cache), "repaired" (damaged
    entries deleted and compiled again), "completed" (an unfinished cache finished) or
    "uncached" (compiled in memory only)."""
    deleted_groups: int
    """Entry groups deleted as damaged (a kernel's files, its gufunc wrapper's included)."""
    waited_seconds: float
    seconds: float

    def describe(self) -> str:
        """One line for a log or the CLI."""
        what = {
            "loaded": "loaded from",
            "compiled": "compiled into",
            "repaired": f"repaired ({self.deleted_groups} damaged entries compiled again) in",
            "completed": "completed (an unfinished cache) in",
            "uncached": "compiled in memory (the cache cannot be used):",
        }[self.action]
        line = f"kernels {what} {self.directory} in {self.seconds:.1f} s"
        if self.waited_seconds >= 1:
            line += f", {self.waited_seconds:.1f} s of it waiting for another process"
        return line


class KernelCache:
    """The guard over one cache directory (one per process: :data:`guard`)."""

    def __init__(self) -> None:
        self.mode = Mode.UNCHECKED
        self.lock = ProcessLock()
        self._dropped: set[str] = set()
        self._write_failed = False
        self._scope: tuple[pathlib.Path, list[pathlib.Path]] | None = None
        self._decide = threading.Lock()  # the mode is decided once, by one thread
        self._local = threading.local()  # per thread: .stack of sections, .busy

    @property
    def root(self) -> pathlib.Path:
        """The cache directory numba writes to (``numba.config.CACHE_DIR``)."""
        return pathlib.Path(numba.config.CACHE_DIR)  # type: ignore[attr-defined]

    def scope(self) -> list[pathlib.Path]:
        """The sub-directories numba uses for this package's source directories."""
        root = self.root
        if self._scope is None or self._scope[0] != root:
            folders = {path.parent for path in PACKAGE_ROOT.rglob("*.py")}
            locator = caching.UserProvidedCacheLocator
            names = {locator.get_suitable_cache_subpath(str(folder / "_.py")) for folder in folders}
            self._scope = root, sorted(root / name for name in names)
        return self._scope[1]

    def owns(self, cache: caching.Cache) -> bool:
        """Whether a numba cache object holds one of this package's kernels: in its scope, or
        where numba falls back to when the directory is not writable (beside the source, or
        numba's own user-wide cache, under the same sub-directory name)."""
        path = pathlib.Path(cache.cache_path)
        names = {folder.name for folder in self.scope()}
        return path.name in names or PACKAGE_ROOT in path.parents

    def in_root(self, cache: caching.Cache) -> bool:
        """Whether the cache object's entries are in the guarded directory (numba uses
        another when it cannot write there: those are neither loaded nor written)."""
        return pathlib.Path(cache.cache_path).parent == self.root

    # --- the directory ---------------------------------------------------------------------

    def files(self) -> dict[str, pathlib.Path]:
        """Every file in scope, by its name relative to the root (``subdir/name``)."""
        found: dict[str, pathlib.Path] = {}
        for folder in self.scope():
            if folder.is_dir():
                for path in folder.iterdir():
                    if path.is_file():
                        found[f"{folder.name}/{path.name}"] = path
        return found

    def verify(self) -> Verdict:
        """The directory against its journal (call with the lock held)."""
        header, listed, sealed = Journal(self.root).read()
        if header != machine_header():
            return Verdict(False, frozenset(), set(), {})
        present = self.files()
        condemned = {group_of(name) for name in listed if name not in present}
        sound: dict[str, Record] = {}
        for name, path in present.items():
            record = listed.get(name)
            if (
                record is None
                or path.stat().st_size != record.size
                or file_digest(path) != record.sha256
            ):
                condemned.add(group_of(name))
            else:
                sound[name] = record
        sound = {name: r for name, r in sound.items() if group_of(name) not in condemned}
        return Verdict(True, sealed, condemned, sound)

    def _reset(self, verdict: Verdict) -> int:
        """Delete what the verdict condemns (everything in scope if the header differs) and
        start the journal anew with the sound files (keeping a seal only if nothing was
        deleted). Returns the number of groups deleted."""
        present = self.files()
        keep = verdict.sound if verdict.header_matches else {}
        doomed = [name for name in present if name not in keep]
        for name in doomed:
            present[name].unlink(missing_ok=True)
        journal = Journal(self.root)
        journal.rewrite(machine_header(), keep)
        if verdict.header_matches and not doomed and verdict.sealed_tasks:
            journal.seal(verdict.sealed_tasks)
        return len({group_of(name) for name in doomed})

    def stamps(self) -> dict[str, tuple[int, int]]:
        """(size, mtime in ns) of every file in scope."""
        stamps: dict[str, tuple[int, int]] = {}
        for name, path in self.files().items():
            with contextlib.suppress(FileNotFoundError):
                status = path.stat()
                stamps[name] = (status.st_size, status.st_mtime_ns)
        return stamps

    # --- the mode --------------------------------------------------------------------------

    def _settle(self, verdict: Verdict) -> Verdict:
        """With the lock held: delete what is damaged (so that what is left may be loaded)."""
        if verdict.intact or (not verdict.header_matches and not self.files()):
            if not verdict.header_matches:
                Journal(self.root).rewrite(machine_header(), {})
                verdict = Verdict(True, frozenset(), set(), {})
            return verdict
        deleted = self._reset(verdict)
        log.warning(
            "kernel cache %s: %d damaged or foreign entries deleted (compiled again as needed)",
            self.root,
            deleted,
        )
        return self.verify()

    def check(self) -> None:
        """At this process's first cache lookup, when it did not warm up (numba's compiler
        lock is held, so no other thread of this process compiles meanwhile): repair what is
        damaged, then read freely if the cache is sealed for the whole warm-up, or else write
        section by section, starting with the section under way."""
        with self._decide:
            if self.mode is not Mode.UNCHECKED:
                return
            if not self.lock.available(self.root):
                self.mode = Mode.OFF
                return
            with self._busy():
                self.lock.acquire(self.root)
                try:
                    verdict = self._settle(self.verify())
                finally:
                    self.lock.release()
            complete = verdict.complete_for(task_names(_warmup.tasks()))
            self.mode = Mode.READ if complete else Mode.SECTIONS
            if self.mode is Mode.SECTIONS:
                self._hold_current_section()

    def _hold_current_section(self) -> None:
        """The section this thread is in holds the lock from now until numba lets go."""
        stack: list[bool] = self._local.__dict__.setdefault("stack", [])
        if stack and not stack[-1]:
            self.lock.acquire(self.root, announce=False)
            stack[-1] = True

    @contextlib.contextmanager
    def _busy(self) -> Iterator[None]:
        """This thread does the guard's own work: numba sections it opens hold nothing."""
        self._local.busy = True
        try:
            yield
        finally:
            self._local.busy = False

    @contextlib.contextmanager
    def _alone(self) -> Iterator[None]:
        """No other thread of this process compiles (numba's compiler lock), and what numba
        does meanwhile on this thread is the guard's own work."""
        with global_compiler_lock, self._busy():
            yield

    def prepare(self, tasks: Sequence[Callable[[], None]] | None = None) -> Outcome:
        """Run the warm-up ``tasks`` (default: every registered one) against a sound cache:
        loaded if it is sealed for them, or else compiled (what is missing) while this process
        holds the lock, and sealed. Any number of processes and threads may call it at once."""
        tasks = _warmup.tasks() if tasks is None else tasks
        names = task_names(tasks)
        started = time.monotonic()
        if not self.lock.available(self.root):
            with self._decide:
                self.mode = Mode.OFF
            _run(tasks)
            return Outcome(self.root, "uncached", 0, 0.0, time.monotonic() - started)
        waited = self.lock.acquire(self.root)
        try:
            with self._alone():
                verdict = self.verify()
                loading = verdict.complete_for(names)
                deleted = 0 if verdict.intact else self._reset(verdict)
                self._write_failed = False
                with self._decide:
                    self.mode = Mode.READ if loading else Mode.WRITE
            if not loading:
                _run(tasks)
                # A deleted group may have been another task's: then only these are vouched for.
                self._seal(names if deleted else names | verdict.sealed_tasks)
        finally:
            if self.mode is Mode.WRITE:
                with self._decide:
                    self.mode = Mode.SECTIONS
            self.lock.release()
        if loading:
            _run(tasks)
            action = "loaded"
        elif not verdict.header_matches or not verdict.sound:
            action = "compiled"
        else:
            action = "repaired" if deleted else "completed"
        return Outcome(self.root, action, deleted, waited, time.monotonic() - started)

    def _seal(self, names: frozenset[str]) -> None:
        """After the warm-up's tasks ran as the writer: seal the cache for them, unless a write
        failed (then the next warm-up completes it). Read only from then on, if the seal covers
        the whole warm-up."""
        with self._alone():
            if self._write_failed:
                return
            Journal(self.root).seal(names)
            with self._decide:
                complete = names >= task_names(_warmup.tasks())
                self.mode = Mode.READ if complete else Mode.SECTIONS

    # --- numba's side ----------------------------------------------------------------------

    def section_started(self) -> None:
        """numba takes its compiler lock (a compilation, a cache lookup): in a process that
        writes section by section, hold the lock file until it lets go. Sections the guard's
        own work opens hold nothing."""
        stack: list[bool] = self._local.__dict__.setdefault("stack", [])
        holds = self.mode is Mode.SECTIONS and not getattr(self._local, "busy", False)
        if holds:
            self.lock.acquire(self.root, announce=False)
        stack.append(holds)

    def section_ended(self) -> None:
        stack: list[bool] = self._local.__dict__.setdefault("stack", [])
        if stack and stack.pop():
            self.lock.release()

    def may_load(self) -> bool:
        return self.mode in (Mode.READ, Mode.SECTIONS, Mode.WRITE)

    def may_save(self) -> bool:
        return self.mode in (Mode.SECTIONS, Mode.WRITE)

    def save(self, cache: caching.Cache, sig: Any, data: Any) -> None:
        """numba's save and the journal's record of the files it wrote (those whose size or
        time changed; the lock is held, so no other process wrote meanwhile). A failed write
        (a full disk) leaves the kernel in memory and keeps a warm-up from sealing."""
        try:
            before = self.stamps()
            _numba_save(cache, sig, data)
            written = {
                name: Record(stamp[0], file_digest(self.root / name))
                for name, stamp in self.stamps().items()
                if before.get(name) != stamp
            }
            if written:
                Journal(self.root).append(written)
        except OSError as error:
            self._write_failed = True
            log.warning("kernel cache %s: %s not saved: %s", self.root, cache, error)

    def dropped(self, cache: caching.Cache) -> None:
        """A save refused (a sealed cache is only read): said once per kernel."""
        name = str(cache)
        if name not in self._dropped:
            self._dropped.add(name)
            log.warning(
                "kernel %s compiled outside the warm-up: kept in memory only, so every worker "
                "compiles it again where it is first used (register it with worldgen._warmup)",
                name,
            )

    def after_fork_in_child(self) -> None:
        """A forked child shares the parent's lock descriptor: it gets its own, and decides
        its mode afresh."""
        self.lock.forget()
        self._decide = threading.Lock()
        self._local = threading.local()
        self.mode = Mode.UNCHECKED


def _run(tasks: Sequence[Callable[[], None]]) -> None:
    for task in tasks:
        task()


guard = KernelCache()

_numba_load: Callable[[caching.Cache, Any, Any], Any] = caching.Cache.load_overload
_numba_save: Callable[[caching.Cache, Any, Any], None] = caching.Cache.save_overload


def _guarded_load(self: caching.Cache, sig: Any, target_context: Any) -> Any:
    if not guard.owns(self):
        return _numba_load(self, sig, target_context)
    if guard.mode is Mode.UNCHECKED:
        guard.check()
    if guard.may_load() and guard.in_root(self):
        return _numba_load(self, sig, target_context)
    return None


def _guarded_save(self: caching.Cache, sig: Any, data: Any) -> None:
    if not guard.owns(self):
        _numba_save(self, sig, data)
        return
    if guard.mode is Mode.UNCHECKED:
        guard.check()
    if guard.may_save() and guard.in_root(self):
        guard.save(self, sig, data)
    else:
        guard.dropped(self)


class _CompilerLockListener(numba_event.Listener):
    """numba's compiler lock, taken and let go: the sections of rule 1."""

    def on_start(self, event: numba_event.Event) -> None:
        guard.section_started()

    def on_end(self, event: numba_event.Event) -> None:
        guard.section_ended()


def install() -> None:
    """Select the directory and put the guard between numba's dispatchers and its cache."""
    select()
    caching.Cache.load_overload = _guarded_load  # type: ignore[method-assign]
    caching.Cache.save_overload = _guarded_save  # type: ignore[method-assign]
    numba_event.register("numba:compiler_lock", _CompilerLockListener())
    os.register_at_fork(after_in_child=guard.after_fork_in_child)


install()
