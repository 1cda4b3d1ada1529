#!/usr/bin/env python3
"""Checks every #include against the module layering of ARCHITECTURE.md.

An arrow "may include and link"; anything not listed is forbidden. Exits 1 and names each
offending line. Run from anywhere: `python3 tools/check_layering.py`.
"""
import pathlib
import re
import sys

ROOT = pathlib.Path(__file__).resolve().parent.parent

# module -> (source folders, modules it may include, third-party header prefixes it may include)
MODULES = {
    "base": (["libgbuf/base"], {"base"}, set()),
    "gbuf": (["libgbuf/include", "libgbuf/src"], {"base", "gbuf"},
             {"Eigen", "tbb", "OpenImageIO", "OpenMesh", "CGAL", "toml++"}),
    "toolpath": (["cam/toolpath"], {"base", "toolpath"}, set()),
    "cam": (["cam/include", "cam/src"], {"base", "gbuf", "toolpath", "cam"}, {"Eigen", "tbb"}),
    "postproc": (["postproc"], {"base", "toolpath", "postproc"}, set()),
    "machines": (["machines"], {"base", "machines"}, {"modbus", "libserialport"}),
    "render": (["render"], {"base", "gbuf", "render"}, {"Eigen", "tbb", "OpenImageIO", "toml++"}),
}
# Never in a public header (include/ folders): heavy types stay behind flat arrays and Raster<T>.
PRIVATE_ONLY = {"OpenImageIO", "OpenMesh", "CGAL", "modbus", "libserialport", "toml++"}
INCLUDE = re.compile(r'^\s*#\s*include\s*([<"])([^>"]+)[>"]')


def module_of_header(path):
    if path.startswith("gbuf/base/"):
        return "base"
    if path.startswith("gbuf/"):
        return "gbuf"
    if path == "cam/toolpath.h":
        return "toolpath"
    for m in ("cam", "postproc", "machines", "render"):
        if path.startswith(m + "/"):
            return m
    return None


def is_std(name):
    # Standard headers have no extension (<vector>) or are the C headers (<cmath> style).
    return "/" not in name and "." not in name


def main():
    errors = []
    for mod, (folders, allowed, third) in MODULES.items():
        for folder in folders:
            base = ROOT / folder
            if not base.exists():
                continue
            for f in sorted(base.rglob("*")):
                if f.suffix not in (".h", ".hpp", ".cpp", ".cc"):
                    continue
                public = "/include/" in f.as_posix() or mod == "base"
                for n, line in enumerate(f.read_text(errors="replace").splitlines(), 1):
                    m = INCLUDE.match(line)
                    if not m:
                        continue
                    kind, name = m.groups()
                    where = f"{f.relative_to(ROOT)}:{n}"
                    if kind == '"':
                        target = module_of_header(name)
                        if target is None:
                            if not (f.parent / name).exists():
                                errors.append(f"{where}: \"{name}\" is neither a module header nor a "
                                              "private header next to this file")
                            continue
                        if target not in allowed:
                            errors.append(f"{where}: module '{mod}' may not include '{name}' "
                                          f"(module '{target}')")
                        continue
                    posix = name.endswith(".h") and ("/" not in name or name.startswith("sys/"))
                    if is_std(name) or (mod != "base" and posix):
                        # std headers; POSIX C headers (<unistd.h>, <sys/mman.h>) outside the
                        # header-only base
                        if mod == "base" and not is_std(name):
                            errors.append(f"{where}: gbuf::base is std only, found <{name}>")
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
    sys.exit(main())
