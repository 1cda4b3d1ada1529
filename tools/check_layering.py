#!/usr/bin/env python3
"""Checks every #include against the module layering of ARCHITECTURE.md.

An arrow "may include and link"; anything not listed is forbidden. Exits 1 and names each
offending line. Run from anywhere: `python3 tools/check_layering.py [--root DIR]` (--root: check
another tree, e.g. a copy with a planted include, as the test suite does).

A quoted include names a module header by its path under some module's include/ folder; the
module is found from where that header lives, so a header moved between folders moves between
modules.
"""
import pathlib
import re
import sys

ROOT = pathlib.Path(__file__).resolve().parent.parent

# module -> (source folders, modules it may include, third-party header prefixes it may include).
# A folder listed under a module belongs to it; the first match (most specific) wins.
MODULES = {
    "base": (["libgbuf/base"], {"base"}, set()),
    "toolpath": (["libgbuf/toolpath"], {"base", "toolpath"}, set()),
    "gbuf_io": (["libgbuf/io"], {"base", "gbuf", "gbuf_io"}, {"Eigen", "toml++"}),
    "gbuf_image": (["libgbuf/image"], {"base", "gbuf", "gbuf_io", "gbuf_image"}, {"Eigen", "OpenImageIO"}),
    "gbuf_csgmesh": (["libgbuf/csgmesh"], {"base", "gbuf", "gbuf_csgmesh"}, {"Eigen", "CGAL", "boost"}),
    "gbuf": (["libgbuf/include", "libgbuf/src"], {"base", "gbuf"}, {"Eigen", "tbb"}),
    "jobs": (["cam/jobs"], {"base", "gbuf", "gbuf_io", "gbuf_image", "gbuf_csgmesh", "toolpath", "cam", "postproc", "jobs"},
             {"Eigen", "tbb", "toml++"}),
    "cam": (["cam/include", "cam/src"], {"base", "gbuf", "toolpath", "cam"}, {"Eigen", "tbb"}),
    "postproc": (["postproc"], {"base", "toolpath", "postproc"}, set()),
    "machines_sim": (["machines/sim"], {"base", "toolpath", "machines", "postproc", "machines_sim"},
                     {"modbus", "libserialport"}),
    "machines": (["machines"], {"base", "toolpath", "machines"}, {"modbus", "libserialport"}),
    # The command line parses, prints and writes: it reaches the CAM kernels only through the
    # runner (cam/jobs), whose headers bring the value types it returns.
    "app": (["app"], {"base", "gbuf", "gbuf_io", "gbuf_image", "gbuf_csgmesh", "toolpath", "jobs", "postproc",
                      "render", "machines", "machines_sim", "app"}, {"CLI", "nlohmann", "Eigen", "toml++"}),
    # The Python module (pybind11) is a front end like app/: the runner's headers and the value types.
    "python": (["python"], {"base", "gbuf", "gbuf_io", "toolpath", "jobs", "postproc"}, {"pybind11", "Eigen"}),
    "render": (["render"], {"base", "gbuf", "gbuf_io", "gbuf_image", "gbuf_csgmesh", "render"}, {"Eigen", "tbb", "OpenImageIO", "toml++"}),
}
# Never in a public header (include/ folders): heavy types stay behind flat arrays and Raster<T>.
PRIVATE_ONLY = {"OpenImageIO", "OpenMesh", "CGAL", "modbus", "libserialport", "toml++"}
# POSIX header folders (<sys/socket.h>, <netinet/tcp.h> for sockets in machines/).
POSIX_DIRS = {"sys", "netinet", "arpa", "net"}
INCLUDE = re.compile(r'^\s*#\s*include\s*([<"])([^>"]+)[>"]')


def module_of_file(root, f):
    rel = f.relative_to(root).as_posix()
    best = None
    for mod, (folders, _, _) in MODULES.items():
        for folder in folders:
            if rel.startswith(folder + "/") and (best is None or len(folder) > len(best[1])):
                best = (mod, folder)
    return best[0] if best else None


def header_index(root):
    """Relative include path -> module, from every include/ folder of every module."""
    index = {}
    for mod, (folders, _, _) in MODULES.items():
        for folder in folders:
            top = root / folder
            incs = [top] if top.name == "include" else list(top.rglob("include"))
            for inc in incs:
                if not inc.is_dir():
                    continue
                for h in inc.rglob("*.h"):
                    owner = module_of_file(root, h)
                    index.setdefault(h.relative_to(inc).as_posix(), owner)
    return index


def is_std(name):
    # Standard headers have no extension (<vector>) or are the C headers (<cmath> style).
    return "/" not in name and "." not in name


def main(argv):
    root = ROOT
    if len(argv) >= 2 and argv[0] == "--root":
        root = pathlib.Path(argv[1]).resolve()
    index = header_index(root)
    errors = []
    seen = set()
    for mod, (folders, allowed, third) in MODULES.items():
        for folder in folders:
            base = root / folder
            if not base.exists():
                continue
            for f in sorted(base.rglob("*")):
                if f.suffix not in (".h", ".hpp", ".cpp", ".cc") or f in seen:
                    continue
                if module_of_file(root, f) != mod:
                    continue  # a more specific module's folder (machines/sim inside machines)
                seen.add(f)
                public = "/include/" in f.as_posix() or mod == "base"
                for n, line in enumerate(f.read_text(errors="replace").splitlines(), 1):
                    m = INCLUDE.match(line)
                    if not m:
                        continue
                    kind, name = m.groups()
                    where = f"{f.relative_to(root)}:{n}"
                    if kind == '"':
                        target = index.get(name)
                        if target is None:
                            if not (f.parent / name).exists():
                                errors.append(f"{where}: \"{name}\" is neither a module header nor a "
                                              "private header next to this file")
                            continue
                        if target not in allowed:
                            errors.append(f"{where}: module '{mod}' may not include '{name}' "
                                          f"(module '{target}')")
                        continue
                    posix = name.endswith(".h") and ("/" not in name or name.split("/")[0] in POSIX_DIRS)
                    if is_std(name) or (mod != "base" and posix and name != "zlib.h"):
                        # std headers; POSIX C headers (<unistd.h>, <sys/mman.h>) outside the
                        # header-only base
                        if mod == "base" and not is_std(name):
                            errors.append(f"{where}: gbuf::base is std only, found <{name}>")
                        continue
                    if name == "zlib.h":
                        if mod != "gbuf_io":
                            errors.append(f"{where}: module '{mod}' may not include <zlib.h> (gbuf_io only)")
                        continue
                    prefix = name.split("/")[0]
                    if prefix == "unsupported" and name.startswith("unsupported/Eigen/"):
                        prefix = "Eigen"  # Eigen's own unsupported modules (Polynomials)
                    if prefix not in third:
                        errors.append(f"{where}: module '{mod}' may not include <{name}>")
                    elif public and prefix in PRIVATE_ONLY:
                        errors.append(f"{where}: <{name}> in a public header ({prefix} stays private)")
    for e in errors:
        print(e)
    if errors:
        print(f"layering: {len(errors)} violation(s)")
        return 1
    print("layering: ok")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
