"""What the script benchmarks under bench/ share (cl_tiles.py, verify_strips.py, cl_kinds.py).

Each script drives the gbcam binary, checks its results against a reference (equal checksums,
equal report figures, idiff), exits non-zero on any disagreement before it prints a time, and
prints its markdown section of bench/RESULTS.md on stdout (progress and checks on stderr), like
the benchmark programs bench/run.sh runs. No measured number is written in fixed text: every
figure comes from the run that prints it.
"""
import os
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BUILD = os.environ.get("GBCAM_BUILD_DIR") or os.path.join(ROOT, "build")
GBCAM = os.path.join(BUILD, "app", "gbcam")
BUNNY = os.path.join(BUILD, "_deps", "stl-models", "objects", "bunny.bin.stl")
# The bunny as every section uses it: Y-up file, fitted to 100 mm.
BUNNY_ARGS = [BUNNY, "--up", "y", "--fit", "100"]


def Log(msg):
    print(f"[{os.path.basename(sys.argv[0])}] {msg}", file=sys.stderr, flush=True)


def Fail(msg):
    """A disagreement with the reference (or a failed run): no section, non-zero exit."""
    print(f"bench: disagreement with the reference: {msg}", file=sys.stderr, flush=True)
    sys.exit(1)


class Ran:
    def __init__(self, rc, wall_s, peak_rss_kb, out, err):
        self.rc, self.wall_s, self.peak_rss_kb, self.out, self.err = rc, wall_s, peak_rss_kb, out, err


def Run(args, ok_codes=(0,), cwd=None):
    """Runs a command; returns its exit code, wall seconds, peak resident memory (kB, the
    child's own, from wait4's rusage, as /usr/bin/time -v reports it) and its stdout/stderr.
    Exits the benchmark when the code is not in ok_codes."""
    Log(" ".join(Rel(a) for a in args))
    # Output to files (no pipe to fill while the child runs), then reap the child with its
    # resource usage.
    with tempfile.TemporaryFile() as fo, tempfile.TemporaryFile() as fe, open(os.devnull, "rb") as devnull:
        t0 = time.monotonic()
        p = subprocess.Popen(args, stdin=devnull, stdout=fo, stderr=fe, cwd=cwd)
        _, status, ru = os.wait4(p.pid, 0)
        wall = time.monotonic() - t0
        p.returncode = os.waitstatus_to_exitcode(status)
        fo.seek(0)
        fe.seek(0)
        out = fo.read().decode(errors="replace")
        err = fe.read().decode(errors="replace")
    if p.returncode not in ok_codes:
        sys.stderr.write(err[-4000:])
        Fail(f"{' '.join(Rel(a) for a in args)} exited with {p.returncode}")
    return Ran(p.returncode, wall, ru.ru_maxrss, out, err)


def Rel(path):
    """A path as the section shows it: relative to the repository (build/... for the meshes)."""
    if isinstance(path, str) and os.path.isabs(path):
        if path.startswith(BUILD + os.sep):
            return os.path.join("build", os.path.relpath(path, BUILD))
        if path.startswith(ROOT + os.sep):
            return os.path.relpath(path, ROOT)
        return os.path.join(os.path.basename(os.path.dirname(path)), os.path.basename(path))
    return path


def Kb(kb):
    """kB with thin grouping, as /usr/bin/time -v's figure reads."""
    return f"{kb:,}".replace(",", " ") + " kB"


def Load():
    with open("/proc/loadavg") as f:
        return " ".join(f.read().split()[:3])


def Idiff(a, b):
    """idiff (OpenImageIO) with no tolerance at all: every channel of every pixel equal."""
    r = Run(["idiff", "-fail", "0", "-failpercent", "0", "-warn", "0", a, b], ok_codes=(0, 1, 2, 3, 4, 5, 6))
    return r.rc == 0
