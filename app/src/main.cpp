// gbcam: the command line. The only translation unit that includes CLI11 (~12 CPU-s to compile).
#include <CLI/CLI.hpp>

#include <cstdio>

#include "commands.h"

namespace {

const char* kDialectHelp =
    "G-code dialect: linuxcnc (default), grbl, fanuc, haas, mach3, marlin (default with --machine: the machine's)";
const char* kMachineHelp =
    "Machine to check travel, feed and spindle limits against: haas-vf2, cnc3018, generic, or a TOML file (samples/machines/)";

void AddPart(CLI::App* sub, app::PartArgs& p) {
  sub->add_option("part", p.path, "Part file, in mm: a mesh (STL ASCII or binary, OBJ, OFF, PLY), a CSG tree (OpenSCAD .csg export, or .toml), or a volume (.nrrd/.nhdr scalar grid)")->required();
  sub->add_option("--iso", p.iso, "Volumes: the solid is where the samples are >= this value (default: halfway between the smallest and largest sample)");
  sub->add_option("--up", p.up, "Axis that points up in the file: z (default) or y (e.g. the Stanford bunny)");
  sub->add_option("--scale", p.scale, "Scale factor applied after --up (default 1)");
  sub->add_option("--fit", p.fitMm, "Scale uniformly so the largest bounding-box extent is this many mm");
  sub->add_flag("--keep-holes", p.keepHoles, "Machine an open mesh as it is, so the tool may dive through its holes (default: each hole is capped by a fan from its boundary's centroid)");
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App cli{"gbcam " GBCAM_VERSION " - CAM/NC machining on G-buffers (all lengths in mm, feeds in mm/min)"};
  cli.set_version_flag("--version", std::string("gbcam ") + GBCAM_VERSION);
  cli.require_subcommand(1);
  std::string gridArg;

  app::GbufferArgs gb;
  auto* g = cli.add_subcommand("gbuffer", "Render the part's G-buffer (depth, normal, ids) along -Z");
  AddPart(g, gb.part);
  g->add_option("--pitch", gb.pitchMm, "Pixel pitch in mm")->required();
  g->add_option("--grid", gridArg, "X0,Y0,NX,NY: pixel (i,j) centred at (X0+i*pitch, Y0+j*pitch); default: the part's XY bounding box");
  g->add_option("--out", gb.out, "Output: FILE.exr (float channels Z, N.X/Y/Z, object, face) or FILE.png (16-bit depth)")->required();

  app::ClArgs cl;
  auto* c = cli.add_subcommand("cl", "Cutter-location heights (tool-tip z) on a grid: the inverse offset of the part");
  AddPart(c, cl.part);
  c->add_option("--tool", cl.tool, "Tool: flat:D ball:D bull:D:R vee:D:ANGLE[:TIP] taperball:D:HALF_ANGLE:BALL_D (mm, degrees), or a library tool's name or T<N>")->required();
  c->add_option("--pitch", cl.pitchMm, "CL sample pitch in mm")->required();
  c->add_option("--tool-library", cl.toolLibrary, "TOML tool library (samples/tools/library.toml): --tool may then be a tool's name or T<N>");
  c->add_option("--grid", gridArg, "X0,Y0,NX,NY: sample (i,j) at (X0+i*pitch, Y0+j*pitch); default: the part's XY bounding box");
  c->add_option("--floor", cl.floorZ, "Height where the tool touches nothing (default: the part's lowest z)");
  c->add_option("--depth-pitch", cl.depthPitchMm, "Pitch of the depth buffer the brute-force offset samples (default: --pitch)");
  c->add_option("--method", cl.method, "fast (default): exact inverse offset, triangle-major, equal to drop-cutter at every sample; brute: dilation of the point-sampled depth buffer (may gouge between samples); exact: per-point drop-cutter against every triangle (slow, the reference)");
  c->add_option("--interval", cl.interval, "Also write FILE.exr with channels cl_lo, cl_hi: the certified interval of each sample (fast/exact: the rounding bound; brute: point samples below, conservative max plane with the widened tool above)");
  c->add_option("--out", cl.out, "Output FILE.exr (float channel 'cl')");
  c->add_option("--csv", cl.csv, "Output FILE.csv: header x,y,z then one row per sample, y outer, x inner, 9 decimals");

  app::MillArgs mill;
  auto* m = cli.add_subcommand("mill", "Raster-finish a part (G-buffer, CL, path, verified G-code, pictures, report.json), or run a job file (JOB.toml: roughing, raster, waterline, steep_shallow, rest and pencil operations, each verified on the stock the previous left; see samples/README.md)");
  AddPart(m, mill.part);
  m->add_option("--tool", mill.tool, "Tool: flat:D ball:D bull:D:R vee:D:ANGLE[:TIP] taperball:D:HALF_ANGLE:BALL_D, or a library tool's name or T<N> (default ball:6)");
  m->add_option("--tool-library", mill.toolLibrary, "TOML tool library (samples/tools/library.toml)");
  m->add_option("--stepover", mill.stepoverMm, "Distance between passes, mm (default 0.5; never exceeded)");
  m->add_option("--pitch", mill.pitchMm, "G-buffer and CL sampling pitch, mm (default 0.2)");
  m->add_option("--cl", mill.clMode, "certified (default): CL never below exact drop-cutter, a gouge-free path; sampled: point-sampled CL, faster and tighter, may gouge between samples; exact: exact drop-cutter and exact move checks against the part's mesh (a CSG part meshed at --exact-fn, the tool held its tessellation bound off it), gouge-free and tight, slower");
  m->add_option("--exact-fn", mill.exactFn, "--cl exact on a CSG part: fragments per circle of its mesh (default 96)");
  m->add_option("--verify-pitch", mill.verifyPitch, "Pitch of the independent verification grid, mm (default: --pitch, centres offset from the CL samples)");
  m->add_option("--dialect", mill.dialect, kDialectHelp);
  m->add_option("--machine", mill.machine, kMachineHelp);
  m->add_option("--out", mill.out, "Output folder (created if missing)")->required();
  m->add_option("--stock-to-leave", mill.stockToLeaveMm, "Material left on the part surface, mm (default 0)");
  m->add_option("--feed", mill.feed, "Cutting feed, mm/min (default 1200)");
  m->add_option("--plunge-feed", mill.plunge, "Entry and downward feed, mm/min (default 300)");
  m->add_option("--rpm", mill.rpm, "Spindle speed, rpm (default 12000)");
  m->add_option("--clearance", mill.clearance, "Safe Z above the stock top, mm (default 5)");
  m->add_option("--stock-above", mill.stockAbove, "Box stock top above the part's top, mm (default 1)");
  m->add_option("--chord-tol", mill.chordTol, "Largest rise of the CL above a chord before it is refined, mm (default 0.002)");
  m->add_option("--simplify-tol", mill.simplifyTol, "One-sided simplification tolerance, mm (default 0.002)");
  m->add_flag("--one-way", mill.oneWay, "Cut every pass in +X with a retract between (default: zig-zag)");

  app::DemoArgs demo;
  auto* d = cli.add_subcommand("demo", "The whole chain on a built-in sample part (no input needed)");
  d->add_option("--out", demo.out, "Output folder (default gbcam-demo)");
  d->add_option("--dialect", demo.dialect, kDialectHelp);
  d->add_option("--machine", demo.machine, kMachineHelp);
  d->add_option("--pitch", demo.pitchMm, "Pitch, mm (default 0.1)");

  app::PostArgs post;
  auto* pp = cli.add_subcommand("post", "Read a G-code program strictly and write it for another controller (or check it against a machine)");
  pp->add_option("program", post.program, "G-code program to read")->required();
  pp->add_option("--from", post.from, "Dialect the program was written for: how its words read (default linuxcnc)");
  pp->add_option("--dialect", post.dialect, kDialectHelp);
  pp->add_option("--machine", post.machine, kMachineHelp);
  pp->add_option("--out", post.out, "Program to write (replaced atomically)")->required();
  pp->add_flag("--inch", post.inch, "Write G20 (inch) instead of G21 (mm)");

  app::VerifyArgs ver;
  auto* v = cli.add_subcommand("verify", "Simulate any G-code program on a stock: gouges, leftover, tool load per move, collisions, cycle time, feed-rate control");
  v->add_option("program", ver.program, "G-code program to verify (read strictly, as --from reads it)")->required();
  v->add_option("--from", ver.from, "Dialect the program was written for (default linuxcnc)");
  v->add_option("--part", ver.part.path, "The part the program should make (STL/OBJ/OFF/PLY): deviation = machined - part");
  v->add_option("--up", ver.part.up, "Up axis of the part file: z (default) or y");
  v->add_option("--scale", ver.part.scale, "Scale of the part (after --up)");
  v->add_option("--fit", ver.part.fitMm, "Scale the part so its largest extent is this many mm");
  v->add_option("--stock", ver.stock, "box:X0,Y0,Z0,X1,Y1,Z1 (corners, mm), a mesh (a casting: its top), or a saved stock.exr (from an earlier verify or mill)")->required();
  v->add_option("--stock-floor", ver.stockFloor, "Bottom of the stock, mm (default: the box's Z0, the mesh's lowest z; none for a saved stock)");
  v->add_option("--tool", ver.tools, "Tool: SPEC for every tool, or N=SPEC for tool N (repeat). SPEC: flat:D ball:D bull:D:R vee:D:ANGLE[:TIP] taperball:D:HALF_ANGLE:BALL_D, then ,flutes=N ,flute=L ,shank=D ,reach=L ,holder=D")
      ->allow_extra_args(false);
  v->add_option("--tool-library", ver.toolLibrary, "TOML tool library (samples/tools/library.toml): serves every tool number it holds; --tool N=NAME or N=T<M> picks from it, --tool N=SPEC overrides");  // one SPEC per --tool, so a program path after it stays positional
  v->add_option("--pitch", ver.pitchMm, "Verification pixel pitch, mm (required unless the stock is a saved .exr)");
  v->add_option("--gouge-tol", ver.gougeTol, "Deviation below the part tolerated before it counts as a gouge, mm (default 0.01)");
  v->add_option("--machine", ver.machine, "Machine profile for limits and the cycle-time planner (acceleration, junction deviation, look-ahead): haas-vf2, cnc3018, generic (default), or a TOML file");
  v->add_option("--dialect", ver.dialect, "Dialect of the rescheduled program (default: the machine's)");
  v->add_option("--feed-control", ver.feedControl, "Reschedule feeds for a target load: mrr=MM3_PER_MIN or chip=MM (max chip thickness); writes and verifies rescheduled.*");
  v->add_option("--min-feed", ver.minFeed, "Lowest feed feed control may use, mm/min (default 10)");
  v->add_option("--max-feed", ver.maxFeed, "Highest cutting feed, mm/min (default: the machine's, else 5000)");
  v->add_option("--air-feed", ver.airFeed, "Feed where the tool cuts nothing, mm/min (default: --max-feed)");
  v->add_option("--piece", ver.pieceMm, "Longest piece feed control splits moves into, mm (default 1)");
  v->add_option("--start", ver.start, "X,Y,Z where the tool is when the program starts (default: where the program first puts each axis)");
  v->add_option("--out", ver.out, "Output folder: report.json, deviation.png, machined.png, stock.exr, loads.csv, load.svg")->required();

  app::PartArgs info;
  auto* i = cli.add_subcommand("info", "Read a part and report it: a mesh's topology (triangles, holes, defects), a CSG tree's primitives and tessellation bound, a volume's lattice");
  AddPart(i, info);

  app::PhantomArgs ph;
  auto* phc = cli.add_subcommand("phantom", "Write the synthetic skull-like volume (CT-like scalar grid, iso 0) as NRRD, a volume part to mill");
  phc->add_option("out", ph.out, "Output FILE.nrrd")->required();
  phc->add_option("--samples", ph.samples, "Samples along the longest axis (default 128)");
  phc->add_option("--size", ph.sizeMm, "Length of the longest axis, mm (default 80)");
  phc->add_flag("--raw", ph.raw, "Raw encoding instead of gzip");

  app::TessellateArgs tess;
  auto* ts = cli.add_subcommand("tessellate", "Mesh a CSG part (OpenSCAD .csg or TOML) with CGAL corefinement, honouring $fn/$fa/$fs, and write a binary STL");
  AddPart(ts, tess.part);
  ts->add_option("--out", tess.out, "Output FILE.stl")->required();
  ts->add_option("--fn", tess.fn, "Fragments per circle for every curved primitive (default: each node's $fn/$fa/$fs)");

  app::PreviewArgs pv;
  auto* pvc = cli.add_subcommand("preview", "Draw a part (or a job's part) from any view: NPR line drawings of profiles, creases, boundaries, contour lines and hatching, as PNG or SVG");
  AddPart(pvc, pv.part);
  pvc->add_option("--style", pv.style, "Renderer: npr (line drawing, default)");
  pvc->add_option("--view", pv.view, "top, front, side, iso (default) or camera:EX,EY,EZ,TX,TY,TZ[,FOV] (eye and target in mm, FOV degrees; none: orthographic)");
  pvc->add_option("--fov", pv.fovDeg, "Named views: perspective with this vertical field of view in degrees (default 0: orthographic)");
  pvc->add_option("--lines", pv.lines, "Lines to draw, comma-separated: profile, crease, boundary, contour, hatch, all, none (default profile,crease,boundary)");
  pvc->add_option("--fill", pv.fill, "Surface fill under the lines: toon (shading bands, default), tone (grey shading) or white");
  pvc->add_option("--width", pv.widthPx, "Picture width in pixels (default 1200)");
  pvc->add_option("--height", pv.heightPx, "Picture height in pixels (default: from the part's aspect)");
  pvc->add_option("--crease", pv.creaseDeg, "Crease angle, degrees: surfaces bending more get a crease line (default 30)");
  pvc->add_option("--contour", pv.contourMm, "Contour interval, mm (default 0: about 20 levels over the visible height)");
  pvc->add_option("--hatch-spacing", pv.hatchPx, "Spacing of the densest hatching, pixels (default 3.5)");
  pvc->add_option("--line-style", pv.lineStyles, "Width and colour of a line kind: KIND=WIDTH[:RRGGBB[:OPACITY]] (pixels, hex, 0..1), e.g. profile=3:1a1a80; kinds profile, crease, boundary, contour, hatch, path-cut, path-rapid, path-plunge (repeat)");
  pvc->add_option("--program", pv.program, "G-code program (LinuxCNC words) to draw over the part: cuts blue, plunges orange, rapids red dashed, hidden parts faint");
  pvc->add_option("--out", pv.out, "Output FILE.png (the picture) or FILE.svg (the lines as polylines)")->required();

  cli.add_subcommand("errors", "List gbcam's error codes");

  try {
    cli.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int rc = cli.exit(e);
    return rc == 0 ? 0 : 2;
  }
  if (!gridArg.empty()) {
    app::GridArg& target = g->parsed() ? gb.grid : cl.grid;
    if (std::string err = app::ParseGridArg(gridArg, target); !err.empty()) return app::Fail(err);
  }
  if (g->parsed()) return app::RunGbuffer(gb);
  if (c->parsed()) return app::RunCl(cl);
  if (m->parsed()) return app::RunMill(mill);
  if (d->parsed()) return app::RunDemo(demo);
  if (i->parsed()) return app::RunInfo(info);
  if (pp->parsed()) return app::RunPost(post);
  if (v->parsed()) return app::RunVerify(ver);
  if (phc->parsed()) return app::RunPhantom(ph);
  if (ts->parsed()) return app::RunTessellate(tess);
  if (pvc->parsed()) return app::RunPreview(pv);
  return app::RunErrors();
}
