"""python -m derivations [--check] [--out DIR]: regenerate the casadi functions."""

import argparse
import os
import subprocess
import sys

from . import codegen


def _exported_c(*args):
    """The C export's manifest (``interception.export.c``), written or checked in a
    fresh process, so that it is generated from the casadi files now on disk."""
    root = str(codegen.SOURCE_DIR.parent)
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(filter(None, (root, os.environ.get("PYTHONPATH")))))
    return subprocess.run([sys.executable, "-m", "interception.export.c", *args], cwd=root, env=env,
                          capture_output=True, text=True)


def main(argv=None):
    parser = argparse.ArgumentParser(prog="python -m derivations", description=__doc__)
    parser.add_argument("--check", action="store_true",
                        help="exit 1 and name what is stale instead of writing")
    parser.add_argument("--out", default=codegen.DEFAULT_OUT, help="output folder (default: %(default)s)")
    args = parser.parse_args(argv)
    default_out = os.path.abspath(args.out) == os.path.abspath(codegen.DEFAULT_OUT)
    if args.check:
        reasons = codegen.check(args.out)
        for r in reasons:
            print(f"stale: {r}", file=sys.stderr)
        exported = _exported_c("--check") if default_out else None
        if exported is not None and exported.returncode != 0:
            sys.stderr.write(exported.stderr)
        if reasons or (exported is not None and exported.returncode != 0):
            print("run `interception regenerate` (or `python -m derivations`) and commit the result",
                  file=sys.stderr)
            return 1
        print(f"generated functions in {args.out} are up to date")
        return 0
    names = codegen.write(args.out)
    print(f"wrote {len(names)} files to {args.out}")
    if default_out:
        exported = _exported_c()
        if exported.returncode != 0:
            sys.stderr.write(exported.stderr)
            return 1
        print(exported.stdout.strip())
    return 0


if __name__ == "__main__":
    sys.exit(main())
