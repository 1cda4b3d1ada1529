#!/usr/bin/env python3
"""The layering check must be able to fail: on a copy of the tree, each planted include that
crosses a layer makes it exit 1 and name the line; the unplanted copy passes."""
import pathlib
import shutil
import subprocess
import sys
import tempfile

ROOT = pathlib.Path(__file__).resolve().parent.parent
CHECK = ROOT / "tools" / "check_layering.py"
FOLDERS = ["libgbuf", "cam", "postproc", "machines", "render", "app", "python"]

# (file to plant in, include line, what the message must name)
PLANTS = [
    ("postproc/src/gcode_writer.cpp", '#include "cam/cutter.h"', "module 'postproc' may not include 'cam/cutter.h'"),
    ("postproc/src/gcode_writer.cpp", '#include "gbuf/mesh.h"', "module 'postproc' may not include 'gbuf/mesh.h'"),
    ("cam/src/cutter.cpp", '#include "gbuf/mesh_io.h"', "module 'cam' may not include 'gbuf/mesh_io.h' (module 'gbuf_io')"),
    ("cam/src/cutter.cpp", '#include "postproc/dialect.h"', "module 'cam' may not include 'postproc/dialect.h'"),
    ("libgbuf/src/mesh.cpp", '#include "gbuf/csg_mesh.h"', "module 'gbuf' may not include 'gbuf/csg_mesh.h'"),
    ("libgbuf/src/mesh.cpp", '#include "toolpath/toolpath.h"', "module 'gbuf' may not include 'toolpath/toolpath.h'"),
    ("libgbuf/toolpath/src/toolpath.cpp", '#include "gbuf/grid.h"', "module 'toolpath' may not include 'gbuf/grid.h'"),
    ("libgbuf/include/gbuf/grid.h", "#include <OpenImageIO/imageio.h>", "module 'gbuf' may not include <OpenImageIO/imageio.h>"),
    ("libgbuf/image/include/gbuf/image_io.h", "#include <OpenImageIO/imageio.h>", "in a public header"),
    # machines/ streams lines and knows no geometry and no dialect; libmodbus stays private.
    ("machines/src/streamer.cpp", '#include "postproc/gcode_reader.h"', "module 'machines' may not include 'postproc/gcode_reader.h'"),
    ("machines/src/streamer.cpp", '#include "gbuf/mesh.h"', "module 'machines' may not include 'gbuf/mesh.h'"),
    ("machines/include/machines/modbus.h", "#include <modbus/modbus.h>", "in a public header"),
    ("machines/sim/src/grbl_engine.cpp", '#include "cam/cycle_time.h"', "module 'machines_sim' may not include 'cam/cycle_time.h'"),
    ("postproc/src/resume.cpp", '#include "machines/streamer.h"', "module 'postproc' may not include 'machines/streamer.h'"),
    # render/ sees cam results as values only: never cam, toolpath or postproc.
    ("render/src/npr.cpp", '#include "cam/cutter.h"', "module 'render' may not include 'cam/cutter.h'"),
    ("render/src/lines.cpp", '#include "toolpath/toolpath.h"', "module 'render' may not include 'toolpath/toolpath.h'"),
    ("render/include/render/view.h", '#include "postproc/dialect.h"', "module 'render' may not include 'postproc/dialect.h'"),
    # The Python module is a front end: the runner (cam/jobs) and value types, never the kernels.
    ("python/src/gbcam_module.cpp", '#include "cam/exact_offset.h"', "module 'python' may not include 'cam/exact_offset.h'"),
    ("python/src/gbcam_module.cpp", "#include <OpenImageIO/imageio.h>", "module 'python' may not include <OpenImageIO/imageio.h>"),
]


def run(root):
    r = subprocess.run([sys.executable, str(CHECK), "--root", str(root)], capture_output=True, text=True)
    return r.returncode, r.stdout


def main():
    failures = 0
    with tempfile.TemporaryDirectory() as tmp:
        tmp = pathlib.Path(tmp)
        for folder in FOLDERS:
            if (ROOT / folder).exists():
                shutil.copytree(ROOT / folder, tmp / folder)
        rc, out = run(tmp)
        if rc != 0:
            print("the unplanted copy fails:\n" + out)
            return 1
        for rel, line, expect in PLANTS:
            f = tmp / rel
            if not f.exists():
                print(f"missing {rel}")
                failures += 1
                continue
            original = f.read_text()
            f.write_text(line + "\n" + original)
            rc, out = run(tmp)
            f.write_text(original)
            if rc != 1 or expect not in out or (rel + ":1") not in out:
                print(f"planted {line} in {rel}: exit {rc}, output:\n{out}")
                failures += 1
    print(f"layering self-test: {len(PLANTS) - failures}/{len(PLANTS)} plants caught")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
