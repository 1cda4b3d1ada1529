#!/usr/bin/env bash
# Builds the libFuzzer targets with clang (Debian clang 14) into build-fuzz/.
#   tests/fuzz/build.sh && build-fuzz/mesh_fuzz -max_total_time=600 tests/fuzz/corpus/mesh
#   build-fuzz/gcode_fuzz -max_total_time=600 tests/fuzz/corpus/gcode
set -euo pipefail
cd "$(dirname "$0")/../.."
out=build-fuzz
mkdir -p "$out"
flags=(-std=c++20 -O1 -g -fsanitize=fuzzer,address,undefined -fno-omit-frame-pointer
       -Ilibgbuf/include -Ilibgbuf/base/include -Ilibgbuf/io/include -Ilibgbuf/io/src -I/usr/include/eigen3)
clang++ "${flags[@]}" tests/fuzz/mesh_fuzz.cpp libgbuf/io/src/mesh_io.cpp libgbuf/src/mesh.cpp \
  libgbuf/io/src/file_io.cpp -o "$out/mesh_fuzz"
clang++ "${flags[@]}" -Ilibgbuf/toolpath/include -Ipostproc/include tests/fuzz/gcode_fuzz.cpp \
  postproc/src/gcode_reader.cpp postproc/src/gcode_writer.cpp postproc/src/dialect.cpp \
  postproc/src/machine.cpp libgbuf/toolpath/src/toolpath.cpp libgbuf/toolpath/src/program.cpp -o "$out/gcode_fuzz"
echo "built $out/mesh_fuzz $out/gcode_fuzz"
