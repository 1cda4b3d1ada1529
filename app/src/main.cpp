// gbcam: the command line. The only translation unit that includes CLI11 (~12 CPU-s to compile).
#include <CLI/CLI.hpp>

#include <cstdio>

#include "commands.h"

namespace {

const char* kDialectHelp =
    "G-code dialect: linuxcnc (default), grbl, fanuc, haas, mach3, marlin (default with --machine: the machine's)";
const char* kClHelp =
    "CL model: exact (default for meshes and CSG parts: exact drop-cutter on the mesh, a CSG part on its CGAL mesh with the tool held its tessellation bound off it), certified (default for volumes: a conservative depth plane, never below exact, stands off steep faces), sampled (point samples: may gouge between them; the baseline)";
const char* kToolDefaultsHelp =
    "Defaults: flute length 3 x D, shank = D, holder diameter max(32 mm, 3 x D), reach (tip to holder) the stock's height + the clearance; shank and holder are always checked";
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
  c->add_option("--cl", cl.cl, kClHelp);
  c->add_flag("--oracle", cl.oracle, "With --cl exact: per-point drop-cutter against every triangle instead of the grid engine (slow: the reference the engine is tested against)");
  c->add_option("--exact-fn", cl.exactFn, "--cl exact on a CSG part: fragments per circle of its CGAL mesh (default 96)");
  c->add_option("--depth-pitch", cl.depthPitchMm, "--cl certified or sampled: pitch of the depth plane the offset dilates (default: --pitch)");
  c->add_option("--interval", cl.interval, "Also write FILE.exr with channels cl_lo, cl_hi: where exact drop-cutter on the part lies at each sample (exact: the rounding bound, and 2x the tessellation bound below on a CSG mesh; certified/sampled: the point samples' CL below, the conservative plane's above)");
  c->add_option("--out", cl.out, "Output FILE.exr (float channel 'cl')");
  c->add_option("--mem-limit", cl.memLimit, "Memory budget, e.g. 256M or 2G (default: a quarter of the machine's memory): a larger map is computed tile by tile (each tile with a halo of the tool's reach) and written to --out a strip at a time; the same map to the last bit (--cl exact)");
  c->add_option("--tile", cl.tile, "With --tiles: compute only tile I,J (from 0,0 at the lowest x, y) and write it to --out with its place in the map: a tile job; gbcam cl-merge assembles them");
  c->add_option("--tiles", cl.tiles, "With --tile: the split NX,NY of the grid into near-equal tiles");
  c->add_option("--csv", cl.csv, "Output FILE.csv: header x,y,z then one row per sample, y outer, x inner, 9 decimals");

  app::MillArgs mill;
  auto* m = cli.add_subcommand("mill", "Machine a part from a block (G-buffer, CL, z-level roughing to a stock to leave, then a raster finish; verified G-code, pictures, report.json), or run a job file (JOB.toml: roughing, raster, waterline, steep_shallow, rest and pencil operations, each verified on the stock the previous left; see samples/README.md). --print-job writes the job the flags make");
  AddPart(m, mill.part);
  m->add_option("--tool", mill.tool, std::string("Finishing tool: flat:D ball:D bull:D:R vee:D:ANGLE[:TIP] taperball:D:HALF_ANGLE:BALL_D, then ,flutes=N ,flute=L ,shank=D ,reach=L ,holder=D, or a library tool's name or T<N> (default ball:6). ") + kToolDefaultsHelp);
  m->add_option("--tool-library", mill.toolLibrary, "TOML tool library (samples/tools/library.toml)");
  m->add_option("--stepover", mill.stepoverMm, "Finish: distance between passes, mm (default 0.5; never exceeded)");
  m->add_option("--pitch", mill.pitchMm, "G-buffer and CL map pitch, mm (default 0.2; at most each tool's radius)");
  m->add_option("--cl", mill.clMode, kClHelp);
  m->add_option("--exact-fn", mill.exactFn, "Exact CL on a CSG part: fragments per circle of its CGAL mesh (default 96)");
  m->add_option("--verify-pitch", mill.verifyPitch, "Pitch of the independent verification grid, mm (default: --pitch, centres offset from the CL samples)");
  m->add_option("--dialect", mill.dialect, kDialectHelp);
  m->add_option("--machine", mill.machine, kMachineHelp);
  m->add_option("--out", mill.out, "Output folder (created if missing)");
  m->add_option("--print-job", mill.printJob, "Write the job file these flags make (FILE, or - for stdout); with --out it also runs it");
  m->add_option("--stock-to-leave", mill.stockToLeaveMm, "Material the finish leaves on the part surface, mm (default 0)");
  m->add_option("--feed", mill.feed, "Cutting feed, mm/min (default 1200)");
  m->add_option("--plunge-feed", mill.plunge, "Entry and downward feed, mm/min (default 300)");
  m->add_option("--rpm", mill.rpm, "Spindle speed, rpm (default 12000, within the --machine's spindle range)");
  m->add_option("--clearance", mill.clearance, "Safe Z above the stock top, mm (default 5)");
  m->add_option("--stock-above", mill.stockAbove, "Box stock: its top above the part's top, mm (default 1)");
  m->add_option("--stock-margin", mill.stockMargin, "Box stock: beyond the part in X and Y, mm (default 2)");
  m->add_option("--chord-tol", mill.chordTol, "Deepest cut into the part a straight move may make before it is refined, mm (default 0.002)");
  m->add_option("--simplify-tol", mill.simplifyTol, "One-sided simplification tolerance, mm (default 0.002)");
  m->add_option("--arc-tol", mill.arcTol, "Arc fitting tolerance, one-sided, mm (default 0.005; 0: no arcs)");
  m->add_flag("--one-way", mill.oneWay, "Finish: cut every pass in +X with a retract between (default: zig-zag)");
  m->add_flag("--no-rough", mill.noRough, "Skip the roughing operation (the finish then cuts from the full block)");
  m->add_option("--finish", mill.finish, "The finish: raster (default: passes along X at --stepover), steep_shallow (waterline on faces steeper than 45 degrees, level by level from the top, then the raster on the rest: for a tool whose flutes are shorter than the part's walls), waterline. A finishing --tool without flute= is taken with flutes as long as the stock is tall (written in the job: --print-job shows it)");
  m->add_option("--rough-tool", mill.roughTool, "Roughing tool (default: the finishing tool)");
  m->add_option("--rough-stepdown", mill.roughStepdown, "Roughing: depth per level, mm (default half the roughing tool's diameter; at most its flute length)");
  m->add_option("--rough-stepover", mill.roughStepover, "Roughing: distance between rings, mm (default 40% of its diameter)");
  m->add_option("--rough-allowance", mill.roughAllowance, "Roughing: material it leaves for the finish, radial and axial, mm (default 0.3)");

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

  app::ClMergeArgs clm;
  auto* cm = cli.add_subcommand("cl-merge", "Assemble the tiles of gbcam cl --tile I,J --tiles NX,NY (every tile once, any order) into the whole CL map, identical to the map computed in one piece");
  cm->add_option("tiles", clm.tiles, "Tile files (tile_*.exr)")->required();
  cm->add_option("--out", clm.out, "Output FILE.exr")->required();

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

  cli.add_subcommand("errors", "List gbcam's error codes");

  try {
    cli.parse(argc, argv);
    for (const auto* o : m->get_options())
      if (o->count() > 0 && !o->get_lnames().empty()) mill.given.push_back("--" + o->get_lnames().front());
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
  if (cm->parsed()) return app::RunClMerge(clm);
  if (m->parsed()) return app::RunMill(mill);
  if (d->parsed()) return app::RunDemo(demo);
  if (i->parsed()) return app::RunInfo(info);
  if (pp->parsed()) return app::RunPost(post);
  if (v->parsed()) return app::RunVerify(ver);
  if (phc->parsed()) return app::RunPhantom(ph);
  if (ts->parsed()) return app::RunTessellate(tess);
  return app::RunErrors();
}
