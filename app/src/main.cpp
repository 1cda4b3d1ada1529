// gbcam: the command line. The only translation unit that includes CLI11 (~12 CPU-s to compile).
#include <CLI/CLI.hpp>

#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <string>

#include "commands.h"
#include "job_outputs.h"
#include "keys_cmd.h"
#include "progress.h"
#include "preview_cmd.h"
#include "render_cmd.h"
#include "machines_cmds.h"
#include "gbuf/file_io.h"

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

int Dispatch(CLI::App& cli, app::GbufferArgs& gb, app::ClArgs& cl, app::ClMergeArgs& clm, app::MillArgs& mill,
             app::DemoArgs& demo, app::PartArgs& info, app::PostArgs& post, app::VerifyArgs& ver, app::PhantomArgs& ph,
             app::TessellateArgs& tess, app::RenderArgs& rnd, app::PreviewArgs& pv, app::SendArgs& send,
             app::ControllerSimArgs& sim, app::SpindleArgs& sp, app::KeysArgs& keys);

}  // namespace

int main(int argc, char** argv) {
  // SIGINT/SIGTERM/SIGHUP: remove the outputs being written, say which finished (gbuf/file_io.h).
  gbuf::InstallInterruptCleanup("gbcam");
  CLI::App cli{"gbcam " GBCAM_VERSION " - CAM/NC machining on G-buffers (all lengths in mm, feeds in mm/min)"};
  cli.set_version_flag("--version", std::string("gbcam ") + GBCAM_VERSION);
  cli.require_subcommand(1);
  // Every command takes these, before or after its name (fallthrough to the main parser).
  cli.fallthrough();
  bool quiet = false, verbose = false, json = false;
  cli.add_flag("--quiet,-q", quiet, "No progress on stderr (errors and warnings still)");
  cli.add_flag("--verbose,-v", verbose, "More progress detail on stderr (each stage's time)");
  cli.add_flag("--json", json, "A machine-readable summary on stdout: the report's keys (mill, demo, verify: report.json's object) plus command, exit_code, exit and error; the text for people goes to stderr. Exit statuses: gbcam errors");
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
  auto* m = cli.add_subcommand("mill", "Machine a part from a block (G-buffer, CL, z-level roughing to a stock to leave, a pocket of the part's through holes down through the stock's floor with the roughing's or the finishing tool, whichever fits more of them, then a raster finish; verified G-code, pictures, report.json; a through hole no tool fits is named and fails the job, exit 3), or run a job file (JOB.toml: roughing, raster, waterline, steep_shallow, rest and pencil operations, each verified on the stock the previous left; see samples/README.md). --print-job writes the job the flags make");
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
  m->add_option("--mem-limit", mill.memLimit, "Memory budget, e.g. 2G (default: a quarter of the machine's memory): a job whose grids would exceed it is refused before it starts, saying how much it needs (the job is not tiled; gbcam cl and verify are)");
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
  m->add_option("--work-offset", mill.workOffset, "Work offset the programs run in: G54 (default) .. G59, written in every dialect that has work offsets");
  m->add_option("--origin", mill.origin, "Program zero: model (default: the part file's coordinates), or stock-corner, stock-centre, part-centre, stock-back-right... (corner = front-left), each with -top (default) or -bottom");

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
  v->add_option("--origin", ver.origin, "Where the program's zero lies on the part: model (default: the program's coordinates are the part's), X,Y,Z in the part's coordinates (mm), or as [setup] origin names it: stock-corner, stock-centre-top, part-front-left-bottom, … (stock-… needs a box stock). The program is moved there before it is simulated: a program posted with G54 on the stock's corner verifies on the part as it is");
  v->add_option("--start", ver.start, "X,Y,Z where the tool is when the program starts (default: where the program first puts each axis)");
  v->add_option("--mem-limit", ver.memLimit, "Memory budget, e.g. 256M or 2G (default: a quarter of the machine's memory): a larger verification runs in strips of rows (each with a halo of the largest tool radius), writing stock.exr and deviation.exr a strip at a time; the same figures as in one piece");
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
  auto* pc = cli.add_subcommand("preview", "Picture of a part (or a job's part, or a saved stock.exr) without a scene file: --style npr (default) draws lines from any view (profiles, creases, boundaries, contour lines, hatching) as PNG or SVG; --style photo puts it on a floor under a default light (exact soft shadows)");
  AddPart(pc, pv.part);
  pc->add_option("--style", pv.style, "npr (line drawing, default) or photo (photoreal, analytic soft shadows)");
  pc->add_option("--out", pv.render.outs, "Output: npr FILE.png (the picture) or FILE.svg (the lines as polylines); photo FILE.png (tone-mapped), FILE.exr or FILE.pfm (linear float), repeatable")->required()->allow_extra_args(false);
  pc->add_option("--size", pv.size, "WIDTHxHEIGHT in pixels (photo default 800x600; npr default --width, height from the part's aspect)");
  pc->add_option("--view", pv.view, "npr: top, front, side, iso (default) or camera:EX,EY,EZ,TX,TY,TZ[,FOV] (eye and target in mm, FOV degrees; none: orthographic)");
  pc->add_option("--fov", pv.fovDeg, "npr, named views: perspective with this vertical field of view in degrees (default 0: orthographic)");
  pc->add_option("--lines", pv.lines, "npr: lines to draw, comma-separated: profile, crease, boundary, contour, hatch, all, none (default profile,crease,boundary)");
  pc->add_option("--fill", pv.fill, "npr: surface fill under the lines: toon (shading bands, default), tone (grey shading) or white");
  pc->add_option("--width", pv.widthPx, "npr: picture width in pixels (default 1200)");
  pc->add_option("--height", pv.heightPx, "npr: picture height in pixels (default: from the part's aspect)");
  pc->add_option("--crease", pv.creaseDeg, "npr: crease angle, degrees: surfaces bending more get a crease line (default 30)");
  pc->add_option("--contour", pv.contourMm, "npr: contour interval, mm (default 0: about 20 levels over the visible height)");
  pc->add_option("--hatch-spacing", pv.hatchPx, "npr: spacing of the densest hatching, pixels (default 3.5)");
  pc->add_option("--line-style", pv.lineStyles, "npr: width and colour of a line kind: KIND=WIDTH[:RRGGBB[:OPACITY]] (pixels, hex, 0..1), e.g. profile=3:1a1a80; kinds profile, crease, boundary, contour, hatch, cut, plunge, rapid");
  pc->add_option("--program", pv.program, "npr: G-code program (LinuxCNC words) to draw over the part: cuts blue, plunges orange, rapids red dashed, hidden parts faint");
  pc->add_option("--light", pv.light, "photo: panel (default: a rectangle light above the part), tube (a linear light there) or point");
  pc->add_option("--azimuth", pv.azimuthDeg, "photo: camera direction about +Z from +X, degrees (default -60)");
  pc->add_option("--elevation", pv.elevationDeg, "photo: camera height above the horizon, degrees (default 35)");
  pc->add_option("--fill-light", pv.fillLight, "photo: strength of a dim fill light at the camera (its shadows stay hidden behind what is seen), relative to the key light (default 0.2; 0: none)");
  pc->add_flag("--no-floor", pv.noFloor, "photo: no floor under the part");
  pc->add_option("--mode", pv.render.mode, "photo: exact (default) or mc:N");
  pc->add_option("--aa", pv.render.aa, "photo: exact (default: exact coverage by the cross scan buffer) or ss:N (N sub-samples per pixel)");
  pc->add_option("--filter", pv.render.filter, "photo: pixel filter of --aa exact: box (default) or tent");
  pc->add_option("--exposure", pv.render.exposure, "photo: PNG exposure in stops (default 0: a surface at the part's centre turned to the light shows its albedo)");

  app::SendArgs send;
  auto* sd = cli.add_subcommand("send", "Stream a G-code program to a grbl controller (serial port, pty or TCP) or to the PLC job link, one ok/error per line; exit 0 when every line was acknowledged, 4 when the job stopped (the message names the line, its move and why, and the line to resume at)");
  sd->add_option("program", send.program, "G-code program to send")->required();
  sd->add_option("--to", send.to, "grbl:/dev/ttyUSB0[@115200[:8N1]] (serial or pty), grbl+tcp://HOST:PORT, plc+tcp://HOST:PORT or plc:/dev/ttyUSB0[@19200[:8N1]] (Modbus job link)")->required();
  sd->add_flag("--check", send.check, "Dry run in grbl's check mode ($C): every line parsed, nothing moves; reports every error");
  sd->add_option("--from-line", send.fromLine, "Resume at this line: first rebuild the modal state (units, distance mode, plane, work offset, tool, spindle with S, coolant, feed) and approach (safe Z, then XY, then down)");
  sd->add_option("--safe-z", send.safeZ, "Resume: height to travel at, mm in work coordinates (default: the program's highest Z before the line)");
  sd->add_option("--spin-up", send.spinUpS, "Resume: seconds to dwell after starting the spindle (default 3)");
  sd->add_option("--from", send.from, "Dialect the program was written for (default grbl)");
  sd->add_option("--machine", send.machine, "Machine profile for the time estimate (acceleration, look-ahead): a built-in name or a TOML file");
  sd->add_flag("--unlock", send.unlock, "The controller is in alarm: unlock it ($X) before sending (only where the position is known)");
  sd->add_flag("--home", send.home, "The controller is in alarm: home it ($H) before sending");
  sd->add_flag("--send-response", send.sendResponse, "One line per reply instead of character counting (slower; for controllers that do not count)");
  sd->add_flag("--strip-comments", send.stripComments, "Send lines without comments (grbl takes '?', '!', '~' and non-ASCII bytes as real-time commands even inside comments)");
  sd->add_flag("--auto-resume", send.autoResume, "Answer program pauses (M0, e.g. grbl tool changes) with cycle start at once: for a simulated controller, never where a tool change needs hands");
  sd->add_flag("--keep-going", send.keepGoing, "Do not stop at the first error:N (the default stops, holds and resets so nothing after it runs)");
  sd->add_option("--baud", send.baud, "Serial baud rate when --to gives none (default 115200)");
  sd->add_option("--dtr", send.dtr, "Serial: set DTR on or off after opening (many Arduino grbl boards reset when DTR rises; default: as the driver leaves it)");
  sd->add_option("--rts", send.rts, "Serial: set RTS on or off after opening");
  sd->add_option("--plc-unit", send.plcUnit, "plc targets: Modbus unit id of the job controller (default 2)");
  sd->add_option("--timeout-scale", send.timeoutScale, "Multiply every time limit (slow radio or network bridges; default 1)");

  app::ControllerSimArgs sim;
  auto* cs = cli.add_subcommand("controller-sim", "Run a simulated controller for tests and demos: grbl (127-byte RX buffer, planner, virtual clock, injectable faults) or modbus (a spindle VFD and a PLC job controller); until Ctrl-C");
  cs->require_subcommand(1);
  auto* csg = cs->add_subcommand("grbl", "A simulated grbl 1.1 controller on a pty or a TCP port");
  auto* csm = cs->add_subcommand("modbus", "A simulated Modbus server: the VFD (unit 1) and the PLC job controller (unit 2), Modbus TCP or RTU on a pty");
  for (auto* c : {csg, csm}) {
    c->add_option("--listen", sim.listen, "[HOST:]PORT to listen on (default host 127.0.0.1: loopback unless told otherwise)");
    c->add_option("--pty", sim.pty, "Create a pseudo-terminal and link it at PATH (send with --to grbl:PATH)");
    c->add_option("--serial", sim.serial, "Serve on an existing serial device (one end of a socat pty pair, a null-modem or RS-485 adapter)");
    c->add_option("--duration", sim.duration, "Stop after this many seconds (default: run until interrupted)");
    c->add_option("--time-scale", sim.timeScale, "Machine seconds per real second (default 1)");
  }
  csg->add_option("--log", sim.log, "Write the executed lines to FILE (rewritten atomically as it grows)");
  csg->add_option("--fault", sim.faults, "Inject a fault (repeatable): drop-bytes:LINE[:N], alarm:LINE[:CODE], error:LINE[:CODE], disconnect:LINE, stall:LINE[:SECONDS]");
  csg->add_option("--baud", sim.baud, "Simulated line rate (default 115200; 8N1: 10 bits a byte)");
  csg->add_option("--status-mask", sim.statusMask, "grbl $10 (default 1; 3 adds the planner and RX fill, Bf)");
  csg->add_flag("--homing", sim.homing, "Homing enabled ($22=1): the controller starts in alarm until $H or $X");
  csg->add_option("--accel", sim.accel, "Acceleration, mm/s^2 (default 500)");
  csg->add_option("--max-rate", sim.maxRate, "Maximum rate, mm/min (default 5000)");
  csm->add_option("--vfd", sim.vfd, "The drive's register map: a preset (generic: the default, gs20, yl620) or a TOML file (samples/machines/vfd-*.toml)");
  csm->add_option("--vfd-unit", sim.vfdUnit, "Unit id of the VFD (default 1)");
  csm->add_option("--plc-unit", sim.plcUnit, "Unit id of the PLC job controller (default 2)");
  csm->add_option("--baud", sim.baud, "Baud rate of --serial (default 115200)");
  csm->add_flag("--refuse-multi-write", sim.refuseMultiWrite, "The VFD answers 'write multiple registers' (function 16) with exception 1, as drives that take only 03/06 do");

  app::SpindleArgs sp;
  auto* spc = cli.add_subcommand("spindle", "Control a spindle VFD over Modbus RTU or TCP: start at an rpm, stop, read its status");
  spc->add_option("--to", sp.to, "modbus+tcp://HOST:PORT or modbus:/dev/ttyUSB0[@19200[:8N1]]")->required();
  spc->add_option("--vfd", sp.vfd, "Register map: a preset (generic: the default, gs20, yl620) or a TOML file (samples/machines/vfd-*.toml)");
  spc->add_option("--unit", sp.unit, "Modbus unit id (slave address) of the drive (default 1)");
  spc->add_option("--rpm", sp.rpm, "Run at this speed");
  spc->add_flag("--ccw", sp.ccw, "Run counter-clockwise (reverse)");
  spc->add_flag("--stop", sp.stop, "Stop the spindle");
  spc->add_flag("--status", sp.status, "Read and print the drive's status, output frequency, current and fault code");
  spc->add_flag("--reset-fault", sp.resetFault, "Clear a drive fault");
  spc->add_flag("--wait", sp.wait, "With --rpm: wait until the drive reports the speed (within 2 %)");
  spc->add_option("--wait-timeout", sp.waitS, "Seconds --wait may take (default 20)");
  spc->add_option("--baud", sp.baud, "Serial baud rate when --to gives none (default 19200)");
  spc->add_option("--timeout", sp.timeoutS, "Seconds to wait for each Modbus reply (default 0.5)");
  spc->add_flag("--rs485", sp.rs485, "RTU: put the serial driver in RS-485 mode (adapters that switch direction by RTS)");

  cli.add_subcommand("errors", "List gbcam's exit statuses and error codes (stable numbers, for scripts)");

  app::KeysArgs keys;
  auto* ky = cli.add_subcommand("keys", "The reference of every job-file and scene-file key (unit, default, range) as Markdown, from the readers' own tables (docs/keys.md)");
  ky->add_option("--out", keys.out, "Write it to FILE (default: stdout)");

  try {
    cli.parse(argc, argv);
    for (const auto* o : m->get_options())
      if (o->count() > 0 && !o->get_lnames().empty()) mill.given.push_back("--" + o->get_lnames().front());
  } catch (const CLI::ParseError& e) {
    const bool wantsJson = std::any_of(argv + 1, argv + argc, [](const char* s) { return std::string(s) == "--json"; });
    if (wantsJson && e.get_exit_code() != 0) {
      // The usage message for people on stderr, the summary on stdout.
      std::fprintf(stderr, "gbcam: %s\n", e.what());
      app::LastFailureRecord().message = e.what();
      const std::string summary = app::CommandJson(argc > 1 ? argv[1] : "", 2, "");
      std::fwrite(summary.data(), 1, summary.size(), stdout);
      return 2;
    }
    const int rc = cli.exit(e);
    return rc == 0 ? 0 : 2;
  }
  if (!gridArg.empty()) {
    app::GridArg& target = g->parsed() ? gb.grid : cl.grid;
    if (std::string err = app::ParseGridArg(gridArg, target); !err.empty()) return app::Fail(err);
  }
  app::Settings().verbosity = quiet ? app::Verbosity::kQuiet : verbose ? app::Verbosity::kVerbose : app::Verbosity::kNormal;
  app::Settings().json = json;
  // --json: what the command prints for people is captured (and passed on to stderr), and stdout
  // gets the summary alone.
  int jsonFd = -1;
  std::FILE* captured = nullptr;
  if (json) {
    std::fflush(stdout);
    captured = std::tmpfile();
    jsonFd = captured ? ::dup(1) : -1;
    if (jsonFd < 0 || ::dup2(::fileno(captured), 1) < 0) return app::Fail("--json: cannot capture stdout");
  }
  std::string command;
  for (const auto* s : cli.get_subcommands()) {
    command = s->get_name();
    for (const auto* t : s->get_subcommands()) command += " " + t->get_name();
  }
  const int status = Dispatch(cli, gb, cl, clm, mill, demo, info, post, ver, ph, tess, rnd, pv, send, sim, sp, keys);
  if (json) {
    std::fflush(stdout);
    std::string printed;
    std::rewind(captured);
    char buf[4096];
    size_t n;
    while ((n = std::fread(buf, 1, sizeof buf, captured)) > 0) printed.append(buf, n);
    std::fputs(printed.c_str(), stderr);
    ::dup2(jsonFd, 1);
    ::close(jsonFd);
    const std::string summary = app::CommandJson(command, status, printed);
    std::fwrite(summary.data(), 1, summary.size(), stdout);
    std::fflush(stdout);
  }
  return status;
}

namespace {

int Dispatch(CLI::App& cli, app::GbufferArgs& gb, app::ClArgs& cl, app::ClMergeArgs& clm, app::MillArgs& mill,
             app::DemoArgs& demo, app::PartArgs& info, app::PostArgs& post, app::VerifyArgs& ver, app::PhantomArgs& ph,
             app::TessellateArgs& tess, app::RenderArgs& rnd, app::PreviewArgs& pv, app::SendArgs& send,
             app::ControllerSimArgs& sim, app::SpindleArgs& sp, app::KeysArgs& keys) {
  auto* g = cli.get_subcommand("gbuffer");
  auto* c = cli.get_subcommand("cl");
  auto* cm = cli.get_subcommand("cl-merge");
  auto* m = cli.get_subcommand("mill");
  auto* d = cli.get_subcommand("demo");
  auto* i = cli.get_subcommand("info");
  auto* pp = cli.get_subcommand("post");
  auto* v = cli.get_subcommand("verify");
  auto* phc = cli.get_subcommand("phantom");
  auto* ts = cli.get_subcommand("tessellate");
  auto* rc = cli.get_subcommand("render");
  auto* pc = cli.get_subcommand("preview");
  auto* sd = cli.get_subcommand("send");
  auto* cs = cli.get_subcommand("controller-sim");
  auto* csg = cs->get_subcommand("grbl");
  auto* csm = cs->get_subcommand("modbus");
  auto* spc = cli.get_subcommand("spindle");
  auto* ky = cli.get_subcommand("keys");
  if (ky->parsed()) return app::RunKeys(keys);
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
  if (rc->parsed()) return app::RunRender(rnd);
  if (pc->parsed()) return app::RunPreview(pv);
  if (sd->parsed()) return app::RunSend(send);
  if (csg->parsed()) {
    sim.kind = "grbl";
    return app::RunControllerSim(sim);
  }
  if (csm->parsed()) {
    sim.kind = "modbus";
    return app::RunControllerSim(sim);
  }
  if (spc->parsed()) return app::RunSpindle(sp);
  return app::RunErrors();
}

}  // namespace
