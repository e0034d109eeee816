"""casadi Functions compiled to C with the system compiler, cached on disk.

A Function is generated to C (``casadi.CodeGenerator``), compiled to a shared
library with ``cc -O2 -shared -fPIC`` and loaded back with ``casadi.external``.
The library is cached under a name that is the SHA-256 of the generated source
and of the compiler command and version: the source is the whole definition
(the generated functions of ``interception/generated`` and what composes
them), so any change to either is a new build, and an unchanged one is loaded
in milliseconds. Without a compiler, the Function runs in casadi's virtual
machine (the same arithmetic, several times slower).

Cache directory: ``$INTERCEPTION_CACHE``, else ``$XDG_CACHE_HOME/interception``
(``~/.cache/interception``), else a folder in the system's temporary directory.
No ``-ffast-math`` and no ``-march=native``: the compiled code does the
floating-point operations of the virtual machine, in the same order.
"""

import contextlib
import functools
import hashlib
import os
import pathlib
import shutil
import subprocess
import tempfile
import warnings

import casadi as ca

ENGINES = ("auto", "compiled", "vm")
FLAGS = ("-O2", "-shared", "-fPIC")


def cache_dir():
    """Where the compiled libraries are kept (created if missing)."""
    root = os.environ.get("INTERCEPTION_CACHE")
    if root:
        path = pathlib.Path(root)
    else:
        base = os.environ.get("XDG_CACHE_HOME") or pathlib.Path.home() / ".cache"
        path = pathlib.Path(base) / "interception"
    try:
        path.mkdir(parents=True, exist_ok=True)
        probe = path / f".probe-{os.getpid()}"
        probe.write_text("")
        probe.unlink()
    except OSError:  # read-only home: a private temporary folder
        path = pathlib.Path(tempfile.gettempdir()) / f"interception-{os.getuid()}"
        path.mkdir(parents=True, exist_ok=True)
    return path


@functools.cache
def compiler():
    """(command, version line) of the C compiler (``$CC``, else cc or gcc), or None."""
    for name in filter(None, (os.environ.get("CC"), "cc", "gcc")):
        path = shutil.which(name)
        if path:
            try:
                version = subprocess.run([path, "--version"], capture_output=True, text=True, timeout=30)
            except (OSError, subprocess.SubprocessError):
                continue
            if version.returncode == 0:
                return path, version.stdout.splitlines()[0] if version.stdout else name
    return None


def source(function):
    """The C source of ``function`` and of everything it calls."""
    generator = ca.CodeGenerator(f"{function.name()}.c", {"with_header": False})
    generator.add(function)
    return generator.dump()


def library(function):
    """The path of ``function`` compiled to a shared library (built if not cached),
    or None without a working compiler."""
    cc = compiler()
    if cc is None:
        return None
    text = source(function)
    key = hashlib.sha256("\n".join((text, *cc, *FLAGS, ca.__version__)).encode()).hexdigest()[:24]
    path = cache_dir() / f"{function.name()}-{key}.so"
    if path.exists():
        return path
    with _locked(path):  # concurrent builders of one library (test or sweep workers): one compiles, the others wait
        if path.exists():
            return path
        return _compile(function, text, cc, path)


@contextlib.contextmanager
def _locked(path):
    """An exclusive lock on ``path``'s lock file while the block runs (none where flock is missing)."""
    try:
        import fcntl
    except ImportError:  # not POSIX: builders may compile the same library twice, harmlessly
        yield
        return
    with open(path.with_name(path.name + ".lock"), "a") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(lock, fcntl.LOCK_UN)


def _compile(function, text, cc, path):
    with tempfile.TemporaryDirectory(dir=path.parent) as work:
        c_file = pathlib.Path(work) / f"{function.name()}.c"
        c_file.write_text(text)
        built = pathlib.Path(work) / path.name
        result = subprocess.run([cc[0], *FLAGS, "-o", str(built), str(c_file), "-lm"], capture_output=True,
                                text=True)
        if result.returncode != 0:
            lines = (result.stderr or result.stdout).strip().splitlines()
            warnings.warn(f"compiling {function.name()} failed ({lines[0] if lines else result.returncode}); "
                          "running in casadi's virtual machine", RuntimeWarning, stacklevel=4)
            return None
        os.replace(built, path)  # atomic: concurrent builders leave one complete library
    return path


def compiled(function, engine="auto"):
    """``function`` ready to evaluate: compiled (``"compiled"``, or ``"auto"``
    when a compiler works) or as it is, in casadi's virtual machine (``"vm"``).

    Raises
    ------
    ValueError
        An unknown engine, or ``"compiled"`` without a working C compiler.
    """
    if engine not in ENGINES:
        raise ValueError(f"engine must be one of {', '.join(ENGINES)}, got {engine!r}")
    if engine == "vm":
        return function
    path = library(function)
    if path is None:
        if engine == "compiled":
            raise ValueError("engine 'compiled' needs a working C compiler (cc, gcc or $CC); use engine 'vm'")
        return function
    return ca.external(function.name(), str(path))
