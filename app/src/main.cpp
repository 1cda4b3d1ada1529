// gbcam: the command line. The only translation unit that includes CLI11 (~12 CPU-s to compile).
#include <CLI/CLI.hpp>

#include <cstdio>

#include "commands.h"
#include "preview_cmd.h"
#include "render_cmd.h"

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

  app::RenderArgs rnd;
  auto* rc = cli.add_subcommand("render", "Render a photoreal scene file (TOML: camera, objects, point/linear/area lights; samples/render/README.md) with exact soft shadows (light clipping on the ray-oriented buffer) or Monte Carlo light samples");
  rc->add_option("scene", rnd.scene, "Scene file (.toml)")->required();
  rc->add_option("--out", rnd.outs, "Image: FILE.exr or FILE.pfm (linear float RGB radiance) or FILE.png (sRGB, exposure then clip); repeat for several")->required()->allow_extra_args(false);
  rc->add_option("--mode", rnd.mode, "exact (light clipping and closed forms, no sampling) or mc:N (N stratified light samples per shaded point); default: the scene's [render] mode, else exact");
  rc->add_option("--aa", rnd.aa, "Anti-aliasing: exact (the cross scan buffer: every visible piece's exact area in each pixel, point-light shadows in two passes) or ss:N (N = K*K sub-samples per pixel, their mean; a bare K means K x K); default: the scene's, else exact");
  rc->add_option("--filter", rnd.filter, "Pixel filter of --aa exact: box (the pixel's square, default) or tent (1-|dx|)(1-|dy|) over 2 x 2 pixels, integrated exactly");
  rc->add_option("--zoom", rnd.zoom, "Re-render from the cross scan buffer at this scale (output pixels per camera pixel, e.g. 8), without redoing visibility; with --crop, only that window");
  rc->add_option("--crop", rnd.crop, "X,Y,W,H: the window (in the camera's pixels, from the top left) to re-render from the buffer");
  rc->add_option("--exposure", rnd.exposure, "PNG exposure in stops (linear value times 2^EV before the sRGB curve); default: the scene's, else 0");
  rc->add_flag("--no-buffer", rnd.noBuffer, "Test every polygon at every point instead of the ray-oriented buffer's candidates (the baseline it is measured against; slow)");

  app::PreviewArgs pv;
  auto* pc = cli.add_subcommand("preview", "Picture of a part or machined stock without a scene file: --style photo puts it on a floor under a default panel light (exact soft shadows)");
  AddPart(pc, pv.part);
  pc->add_option("--style", pv.style, "photo (photoreal, analytic soft shadows)");
  pc->add_option("--light", pv.light, "panel (default: a rectangle light above the part), tube (a linear light there) or point");
  pc->add_option("--size", pv.size, "WIDTHxHEIGHT in pixels (default 800x600)");
  pc->add_option("--azimuth", pv.azimuthDeg, "Camera direction about +Z from +X, degrees (default -60)");
  pc->add_option("--elevation", pv.elevationDeg, "Camera height above the horizon, degrees (default 35)");
  pc->add_option("--fill", pv.fill, "Strength of a dim fill light at the camera (its shadows stay hidden behind what is seen), relative to the key light (default 0.2; 0: none)");
  pc->add_flag("--no-floor", pv.noFloor, "No floor under the part");
  pc->add_option("--out", pv.render.outs, "Image: FILE.png (tone-mapped), FILE.exr or FILE.pfm (linear float); repeat for several")->required()->allow_extra_args(false);
  pc->add_option("--mode", pv.render.mode, "exact (default) or mc:N");
  pc->add_option("--aa", pv.render.aa, "exact (default: exact coverage by the cross scan buffer) or ss:N (N sub-samples per pixel)");
  pc->add_option("--filter", pv.render.filter, "Pixel filter of --aa exact: box (default) or tent");
  pc->add_option("--exposure", pv.render.exposure, "PNG exposure in stops (default 0: a surface at the part's centre turned to the light shows its albedo)");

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
  if (rc->parsed()) return app::RunRender(rnd);
  if (pc->parsed()) return app::RunPreview(pv);
  return app::RunErrors();
}
