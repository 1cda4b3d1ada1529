#include "jobs/verify.h"

#include <algorithm>
#include <charconv>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <functional>
#include <memory>

#include "gbuf/base/number_format.h"
#include "gbuf/contours.h"
#include "gbuf/file_io.h"
#include "gbuf/image_io.h"
#include "gbuf/rasterize.h"
#include "postproc/gcode_reader.h"
#include "postproc/gcode_writer.h"

namespace jobs {

using gbuf::ErrorCode;
using gbuf::FormatFixed;
using gbuf::Raster;
using gbuf::Status;

namespace {

// Runs one stage: progress (when given), timing entry in `out.timings`.
template <class Out, class F>
auto Timed(Out& out, const ProgressFn& pr, const std::string& key, const std::string& what, F&& f) {
  if (pr) pr(what, false, 0);
  const auto t0 = std::chrono::steady_clock::now();
  auto r = f();
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (pr) pr(what, true, s);
  out.timings.emplace_back(key, s);
  return r;
}

bool Num(std::string_view s, double& v) {
  auto [p, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  return !s.empty() && ec == std::errc() && p == s.data() + s.size() && std::isfinite(v);
}

std::string Lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

}  // namespace

gbuf::DeviationScale HonestScale(double rangeMm, double gougeTolMm, const cam::DeviationStats& d) {
  gbuf::DeviationScale s;
  s.rangeMm = rangeMm;
  s.gougeTolMm = gougeTolMm;
  s.gougeMaxMm = -d.maxGougeMm;
  if (d.pixels > 0) {
    s.minMm = d.maxGougeMm;
    s.maxMm = d.maxLeftoverMm;
  }
  return s;
}

gbuf::Expected<StockSpec> ParseStockSpec(const std::string& s) {
  StockSpec sp;
  sp.text = s;
  if (s.rfind("box:", 0) == 0) {
    std::string_view rest(s);
    rest.remove_prefix(4);
    std::vector<std::string_view> parts;
    for (size_t c; (c = rest.find(',')) != std::string_view::npos; rest.remove_prefix(c + 1)) parts.push_back(rest.substr(0, c));
    parts.push_back(rest);
    for (size_t n = 0; n < parts.size() && n < 6; ++n)
      if (!Num(parts[n], sp.box[n]))
        return Status(ErrorCode::kInvalidArgument, "--stock '" + s + "': value " + std::to_string(n + 1) +
                                                       " is not a number (expected box:X0,Y0,Z0,X1,Y1,Z1 in mm)");
    if (parts.size() != 6)
      return Status(ErrorCode::kInvalidArgument, "--stock '" + s + "': expected six numbers box:X0,Y0,Z0,X1,Y1,Z1 (mm)");
    for (int a = 0; a < 3; ++a) {
      if (sp.box[a] > sp.box[a + 3]) std::swap(sp.box[a], sp.box[a + 3]);
      if (!(sp.box[a + 3] - sp.box[a] > 0) || std::fabs(sp.box[a]) > 1e6 || std::fabs(sp.box[a + 3]) > 1e6)
        return Status(ErrorCode::kInvalidArgument, "--stock '" + s + "': the box is empty or beyond ±1e6 mm along " +
                                                       std::string(1, "XYZ"[a]));
    }
    sp.kind = StockSpec::Kind::kBox;
    return sp;
  }
  const std::string ext = Lower(std::filesystem::path(s).extension().string());
  sp.path = s;
  if (ext == ".exr") {
    sp.kind = StockSpec::Kind::kSaved;
  } else if (ext == ".stl" || ext == ".obj" || ext == ".off" || ext == ".ply") {
    sp.kind = StockSpec::Kind::kMesh;
  } else {
    return Status(ErrorCode::kInvalidArgument, "--stock '" + s + "': expected box:X0,Y0,Z0,X1,Y1,Z1, a mesh "
                                                   "(.stl .obj .off .ply: a casting) or a saved stock (.exr)");
  }
  return sp;
}

gbuf::Expected<toolpath::Point3> ProgramZero(const VerifyJob& job) {
  const std::string& o = job.origin;
  if (o.empty() || o == "model") return toolpath::Point3{};
  if (o.find(',') != std::string::npos) {
    double v[3];
    std::string_view rest(o);
    for (int k = 0; k < 3; ++k) {
      const size_t c = rest.find(',');
      if ((k < 2) == (c == std::string_view::npos) || !Num(rest.substr(0, c), v[k]) || std::fabs(v[k]) > 1e6)
        return Status(ErrorCode::kInvalidArgument, "--origin '" + o + "': expected X,Y,Z in mm (within ±1e6), or model, "
                                                       "stock-… or part-… as [setup] origin names them");
      if (c != std::string_view::npos) rest.remove_prefix(c + 1);
    }
    return toolpath::Point3{v[0], v[1], v[2]};
  }
  std::array<double, 6> stock{}, part{};
  if (o.rfind("stock-", 0) == 0 && job.stock.kind != StockSpec::Kind::kBox)
    return Status(ErrorCode::kInvalidArgument, "--origin '" + o + "' needs a box stock (--stock box:X0,Y0,Z0,X1,Y1,Z1) to find its "
                                               "corners; with a mesh or saved stock give --origin X,Y,Z");
  if (o.rfind("part-", 0) == 0 && !job.part)
    return Status(ErrorCode::kInvalidArgument, "--origin '" + o + "' needs --part (the point is on the part's box)");
  if (job.stock.kind == StockSpec::Kind::kBox) std::copy(job.stock.box, job.stock.box + 6, stock.begin());
  if (job.part) {
    const gbuf::Bbox3& b = job.part->stats.bounds;
    part = {b.min.x(), b.min.y(), b.min.z(), b.max.x(), b.max.y(), b.max.z()};
  }
  auto p = OriginPoint(o, stock, part);
  if (!p) return Status(ErrorCode::kInvalidArgument, "--" + p.status().message());
  return toolpath::Point3{(*p)[0], (*p)[1], (*p)[2]};
}

Status AddToolArg(const std::string& arg, cam::ToolTable& tools, const ToolLibrary* library) {
  const size_t eq = arg.find('=');
  const size_t colon = arg.find(':');
  if (eq != std::string::npos && (colon == std::string::npos || eq < colon)) {
    double n = 0;
    if (!Num(std::string_view(arg).substr(0, eq), n) || n < 0 || n > 99999 || n != std::floor(n))
      return {ErrorCode::kInvalidArgument, "--tool '" + arg + "': expected N=SPEC with N a tool number"};
    auto c = ResolveTool(arg.substr(eq + 1), library);
    if (!c) return c.status();
    tools.tools[static_cast<int>(n)] = *c;
    return {};
  }
  auto c = ResolveTool(arg, library);
  if (!c) return c.status();
  if (tools.fallback) return {ErrorCode::kInvalidArgument, "--tool '" + arg + "': a second tool without a number (use N=SPEC)"};
  tools.fallback = *c;
  return {};
}

namespace {


// The largest radius of any tool the table holds (the scallop mask's reach), mm.
double LargestToolRadius(const cam::ToolTable& tools) {
  double R = tools.fallback ? tools.fallback->radius() : 0;
  for (const auto& [n, c] : tools.tools) R = std::max(R, c.radius());
  return R;
}

// The pixels where leftover is scallop: cut by the program, and farther than the largest tool
// radius from any part pixel the program left uncut — the band beside uncut stock is the tool's
// flank, not a cusp between passes. 0: counted, −1: not. (Exact Euclidean distance, gbuf/contours.h.)
Raster<int32_t> ScallopMask(const Raster<int32_t>& owner, const Raster<double>& stock0, const Raster<double>& part,
                            const cam::ToolTable& tools) {
  const gbuf::Grid& g = owner.grid();
  const double R = LargestToolRadius(tools);
  // 0 where the part was left uncut (the pixels the distance is measured to), 1 elsewhere.
  gbuf::Mask open(g, 1);
  for (int j = 0; j < g.ny; ++j)
    for (int i = 0; i < g.nx; ++i)
      if (owner.at(i, j) < 0 && part.at(i, j) != gbuf::kNoHit && stock0.at(i, j) != gbuf::kNoHit) open.at(i, j) = 0;
  const Raster<double> d = gbuf::DistanceToOutside(open, false);
  Raster<int32_t> mask(g, -1);
  for (int j = 0; j < g.ny; ++j)
    for (int i = 0; i < g.nx; ++i)
      if (owner.at(i, j) >= 0 && d.at(i, j) > R) mask.at(i, j) = 0;
  return mask;
}

// Reads, simulates, compares and times one program from `stock0`.
gbuf::Expected<VerifyRun> VerifyProgram(const VerifyJob& job, const std::string& from, const std::string& path,
                                        const std::string& text,
                                        const Raster<double>& stock0,
                                        const Raster<double>* part, double floorZ, Raster<double>& machined,
                                        Raster<double>* deviation, const ProgressFn& pr,
                                        std::vector<std::pair<std::string, double>>& timings, const std::string& tag,
                                        const toolpath::Point3& zero,
                                        const std::function<toolpath::Toolpath(const toolpath::Toolpath&)>& fix = {}) {
  VerifyRun run;
  run.path = path;
  struct T {
    std::vector<std::pair<std::string, double>>& timings;
  } t{timings};
  postproc::ReaderOptions ro;
  ro.dialect = postproc::FindDialect(from);
  ro.start = job.start;
  // The tools' diameters for cutter compensation (G41/G42 D<tool>): the program's path is then
  // the tool's, as the controller moves it.
  for (const auto& [n, c] : job.tools.tools) ro.toolDiametersMm.emplace_back(n, c.diameterMm);
  auto read = Timed(t, pr, tag + "read", "reading " + path, [&] { return postproc::ReadGcode(text, path, ro); });
  if (!read) return read.status();
  if (zero != toolpath::Point3{}) read->toolpath = read->toolpath.Translated(zero);
  run.toolpath = fix ? fix(read->toolpath) : std::move(read->toolpath);
  run.workOffset = read->workOffset;
  run.lines = read->lines;
  run.warnings = read->warnings;

  cam::SimOptions so;
  so.arcChordTolMm = job.arcChordTolMm;
  so.rapidMmPerMin = job.machine.rapidMmPerMin;
  so.part = part;
  so.gougeTolMm = job.gougeTolMm;
  so.floorZ = floorZ;
  machined = stock0.Clone();
  auto sim = Timed(t, pr, tag + "simulate",
                   "simulating " + std::to_string(run.toolpath.size()) + " moves on " + std::to_string(stock0.grid().nx) +
                       " x " + std::to_string(stock0.grid().ny) + " px (exact sweep, tool load per move)",
                   [&] { return cam::Simulate(machined, run.toolpath, job.tools, so); });
  if (!sim) return sim.status();
  run.sim = std::move(sim).value();
  if (part) {
    run.hasPart = true;
    Raster<double> dev;
    run.deviation = cam::MeasureDeviation(machined, *part, so.region, job.gougeTolMm, &dev);
    const Raster<int32_t> mask = ScallopMask(run.sim.owner, stock0, *part, job.tools);
    run.scallop = cam::MeasureDeviation(machined, *part, so.region, job.gougeTolMm, nullptr, &mask);
    run.gouges = cam::FindGouges(dev, &run.sim.owner, job.gougeTolMm, 50);
    if (deviation) *deviation = std::move(dev);
  }
  run.time = Timed(t, pr, tag + "cycle_time", "planning cycle time (" + job.machine.name + ")",
                   [&] { return cam::PlanCycleTime(run.toolpath, KinematicsOf(job.machine)); });
  return run;
}


// loads.csv: one row per motion move.
std::string LoadsCsv(const VerifyRun& r) {
  std::string s = "move,line,op,rapid,length_mm,feed_mm_per_min,nominal_s,planned_s,removed_mm3,mrr_mm3_per_min,"
                  "axial_depth_mm,radial_width_mm,engagement_deg,effective_diameter_mm,chip_thickness_mm,rpm\n";
  for (const cam::MoveLoad& L : r.sim.moves) {
    char buf[512];
    std::snprintf(buf, sizeof buf, "%lld,%d,%d,%d,%.6f,%.3f,%.6f,%.6f,%.6f,%.3f,%.6f,%.6f,%.3f,%.6f,%.6f,%.1f\n",
                  static_cast<long long>(L.move), L.line, L.op, L.rapid ? 1 : 0, L.lengthMm, L.feedMmPerMin, L.timeS,
                  r.time.moveS[static_cast<size_t>(L.move)], L.removedMm3, L.mrrMm3PerMin, L.axialDepthMm,
                  L.radialWidthMm, L.engagementDeg, L.effectiveDiameterMm, L.chipThicknessMm, L.rpm);
    s += buf;
  }
  return s;
}

// load.svg: removal rate and feed against planned time, for the program and its rescheduled twin.
std::string LoadSvg(const VerifyRun& a, const VerifyRun* b, const std::optional<cam::FeedControlOptions>& fc) {
  const double W = 900, left = 80, right = 20, panelH = 190, gap = 60, top = 40;
  struct Series {
    std::vector<std::pair<double, double>> mrr, feed;
    double total = 0;
  };
  auto series = [](const VerifyRun& r) {
    Series s;
    double t = 0;
    for (const cam::MoveLoad& L : r.sim.moves) {
      const double dt = r.time.moveS[static_cast<size_t>(L.move)];
      if (!L.rapid) {
        s.mrr.push_back({t, L.mrrMm3PerMin});
        s.mrr.push_back({t + dt, L.mrrMm3PerMin});
        s.feed.push_back({t, L.feedMmPerMin});
        s.feed.push_back({t + dt, L.feedMmPerMin});
      } else {
        s.mrr.push_back({t, 0});
        s.mrr.push_back({t + dt, 0});
      }
      t += dt;
    }
    s.total = t;
    return s;
  };
  const Series sa = series(a);
  const Series sb = b ? series(*b) : Series{};
  double tMax = std::max({sa.total, sb.total, 1e-9}), mrrMax = 1e-9, feedMax = 1e-9;
  for (const Series* s : {&sa, &sb}) {
    for (auto& p : s->mrr) mrrMax = std::max(mrrMax, p.second);
    for (auto& p : s->feed) feedMax = std::max(feedMax, p.second);
  }
  if (fc && fc->target == cam::FeedTarget::kRemovalRate) mrrMax = std::max(mrrMax, fc->value * 1.2);
  std::string out = "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"900\" height=\"520\" font-family=\"sans-serif\" font-size=\"12\">\n"
                    "<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n";
  auto poly = [&](const std::vector<std::pair<double, double>>& pts, double y0, double vmax, const char* color) {
    if (pts.empty()) return;
    std::string d = "<polyline fill=\"none\" stroke=\"" + std::string(color) + "\" stroke-width=\"1\" points=\"";
    // At most ~4 points per horizontal pixel: keep each pixel's extremes.
    const double w = W - left - right;
    size_t k = 0;
    while (k < pts.size()) {
      const int px = static_cast<int>(pts[k].first / tMax * w);
      double lo = pts[k].second, hi = pts[k].second;
      size_t e = k;
      while (e < pts.size() && static_cast<int>(pts[e].first / tMax * w) == px) {
        lo = std::min(lo, pts[e].second);
        hi = std::max(hi, pts[e].second);
        ++e;
      }
      for (double v : {pts[k].second, lo, hi, pts[e - 1].second}) {
        char buf[64];
        std::snprintf(buf, sizeof buf, "%.1f,%.1f ", left + px, y0 + panelH - std::min(v, vmax) / vmax * panelH);
        d += buf;
      }
      k = e;
    }
    out += d + "\"/>\n";
  };
  auto axes = [&](double y0, double vmax, const std::string& label) {
    char buf[512];
    std::snprintf(buf, sizeof buf,
                  "<rect x=\"%.0f\" y=\"%.0f\" width=\"%.0f\" height=\"%.0f\" fill=\"none\" stroke=\"#888\"/>\n"
                  "<text x=\"%.0f\" y=\"%.0f\">%s</text>\n<text x=\"%.0f\" y=\"%.0f\" text-anchor=\"end\">%.0f</text>\n"
                  "<text x=\"%.0f\" y=\"%.0f\" text-anchor=\"end\">0</text>\n",
                  left, y0, W - left - right, panelH, left, y0 - 6, label.c_str(), left - 4, y0 + 10, vmax, left - 4,
                  y0 + panelH);
    out += buf;
  };
  const double y1 = top, y2 = top + panelH + gap;
  axes(y1, mrrMax, "removal rate, mm^3/min (grey: as programmed, blue: rescheduled)");
  axes(y2, feedMax, "feed, mm/min");
  poly(sa.mrr, y1, mrrMax, "#999");
  poly(sa.feed, y2, feedMax, "#999");
  if (b) {
    poly(sb.mrr, y1, mrrMax, "#1f5fb4");
    poly(sb.feed, y2, feedMax, "#1f5fb4");
  }
  if (fc && fc->target == cam::FeedTarget::kRemovalRate) {
    char buf[256];
    const double y = y1 + panelH - fc->value / mrrMax * panelH;
    std::snprintf(buf, sizeof buf,
                  "<line x1=\"%.0f\" x2=\"%.0f\" y1=\"%.1f\" y2=\"%.1f\" stroke=\"#c33\" stroke-dasharray=\"4 3\"/>\n",
                  left, W - right, y, y);
    out += buf;
  }
  char buf[256];
  std::snprintf(buf, sizeof buf, "<text x=\"%.0f\" y=\"%.0f\">planned time, s (0 .. %.1f)</text>\n", left,
                y2 + panelH + 30, tMax);
  out += buf;
  return out + "</svg>\n";
}

// The deviation picture's linear range: the deepest gouge or the 95th percentile of leftover.
double DeviationRange(const cam::DeviationStats& d) { return std::max({-d.maxGougeMm, d.p95LeftoverMm, 0.01}); }

// What every verification ends with: the machine's limits, the deviation's colour range, the
// loads table and plot.
void FinishOutcome(const VerifyJob& job, VerifyOutcome& out) {
  // The machine's travel, in the program's own coordinates (as the controller sees them without
  // its work offsets).
  const toolpath::Point3& z = out.programZeroMm;
  const bool moved = z != toolpath::Point3{};
  const toolpath::Toolpath asWritten = moved ? out.program.toolpath.Translated({-z.x, -z.y, -z.z}) : toolpath::Toolpath();
  if (Status mc = postproc::CheckMachine(moved ? asWritten : out.program.toolpath, job.machine); !mc.ok()) {
    out.machineCheck = mc.message();
    // Name the program line, as post does.
    if (const int64_t k = mc.move(); k >= 0 && static_cast<size_t>(k) < out.program.toolpath.size() &&
                                     out.program.toolpath.line(static_cast<size_t>(k)) > 0)
      out.machineCheck = "line " + std::to_string(out.program.toolpath.line(static_cast<size_t>(k))) + ": " + mc.message();
  }
  if (out.program.hasPart) {
    const cam::DeviationStats& d = out.program.deviation;
    out.deviationRangeMm = DeviationRange(d);
  }
  out.loadsCsv = LoadsCsv(out.program);
  out.loadSvg = LoadSvg(out.program, out.rescheduled ? &*out.rescheduled : nullptr, job.feedControl);
}

// Row j of a plane written by PlaneExrWriter (value + residual; −∞ is kNoHit, as ReadPlaneExr).
Status ReadPlaneRow(gbuf::PlaneExrReader& rd, const gbuf::Grid& g, int j, std::vector<float>& pairs, double* row) {
  GBUF_RETURN_IF_ERROR(rd.ReadRawRow(g.ny - 1 - j, pairs.data()));
  for (int i = 0; i < g.nx; ++i) {
    const float v = pairs[2 * static_cast<size_t>(i)], r = pairs[2 * static_cast<size_t>(i) + 1];
    row[i] = v == -std::numeric_limits<float>::infinity() ? gbuf::kNoHit : static_cast<double>(v) + static_cast<double>(r);
  }
  return {};
}

// The verification in strips of rows (see VerifyJob::memLimitBytes): the same figures as in one
// piece, one strip of stock, part and owner in memory at a time.
gbuf::Expected<VerifyOutcome> RunVerifyTiled(const VerifyJob& job, const gbuf::Grid& g, double floorZ,
                                             const std::optional<Part>& stockMesh,
                                             std::unique_ptr<gbuf::PlaneExrReader> saved, int64_t estimateOnePiece,
                                             const ProgressFn& pr) {
  VerifyOutcome out;
  auto zero = ProgramZero(job);
  if (!zero) return zero.status();
  out.programZeroMm = *zero;
  out.grid = g;
  out.floorZ = floorZ;
  out.budgetBytes = job.memLimitBytes;
  if (job.feedControl)
    return Status(ErrorCode::kTooLarge, "--feed-control needs the stock in one piece: about " +
                                            std::to_string(estimateOnePiece >> 20) + " MiB, over --mem-limit " +
                                            std::to_string(job.memLimitBytes >> 20) + " MiB");
  if (job.stockExrPath.empty() || job.deviationExrPath.empty())
    return Status(ErrorCode::kInvalidArgument, "a verification in strips writes its stock and deviation as it goes: "
                                               "give both output paths");
  VerifyRun& run = out.program;
  run.path = job.programPath;
  auto text = gbuf::ReadFileBytes(job.programPath);
  if (!text) return text.status();
  postproc::ReaderOptions ro;
  ro.dialect = postproc::FindDialect(job.from);
  ro.start = job.start;
  auto read = Timed(out, pr, "read", "reading " + job.programPath, [&] { return postproc::ReadGcode(*text, job.programPath, ro); });
  if (!read) return read.status();
  run.toolpath = out.programZeroMm != toolpath::Point3{} ? read->toolpath.Translated(out.programZeroMm)
                                                           : std::move(read->toolpath);
  run.workOffset = read->workOffset;
  run.lines = read->lines;
  run.warnings = read->warnings;
  text = std::string();

  cam::SimOptions so;
  so.arcChordTolMm = job.arcChordTolMm;
  so.rapidMmPerMin = job.machine.rapidMmPerMin;
  so.gougeTolMm = job.gougeTolMm;
  so.floorZ = floorZ;
  auto plan = cam::TiledSimulation::Plan(run.toolpath, job.tools, so);
  if (!plan) return plan.status();
  int ops = 0;
  for (const toolpath::Move& m : run.toolpath.moves()) ops += std::holds_alternative<toolpath::ToolChange>(m) ? 1 : 0;
  // Strips: multiples of the simulation's bands, with a halo of the largest tool radius and a pixel.
  const int band = cam::kSimBandRows;
  const double R = LargestToolRadius(job.tools);
  const int halo = (static_cast<int>(std::ceil((R + g.h) / g.h)) + band - 1) / band * band;
  const int64_t held = kVerifyFixedBytes + static_cast<int64_t>(run.toolpath.size()) * 256 +
                       (job.part ? g.size() * cam::DeviationAccumulator::kBytesPerPixel * (2 + std::max(ops, 1)) : 0);
  const int64_t perRow = static_cast<int64_t>(g.nx) * kVerifyStripBytesPerPixel;
  const int64_t rows = (job.memLimitBytes - held) / perRow - 2 * halo;
  if (rows < band)
    return Status(ErrorCode::kTooLarge,
                  "verification of " + std::to_string(g.nx) + " x " + std::to_string(g.ny) + " px needs at least " +
                      std::to_string((held + (band + 2 * halo) * perRow) >> 20) + " MiB in strips (" +
                      std::to_string(estimateOnePiece >> 20) + " MiB in one piece), over --mem-limit " +
                      std::to_string(job.memLimitBytes >> 20) + " MiB");
  const int stripRows = static_cast<int>(std::min<int64_t>(rows / band * band, (g.ny + band - 1) / band * band));
  const int strips = (g.ny + stripRows - 1) / stripRows;
  out.strips = strips;
  out.stripRows = stripRows;
  out.haloRows = halo;
  out.estimatedBytes = held + (stripRows + 2 * halo) * perRow;

  auto stockOut = gbuf::PlaneExrWriter::Open(job.stockExrPath, g, "stock");
  if (!stockOut) return stockOut.status();
  std::unique_ptr<gbuf::PlaneExrWriter> devOut;
  if (job.part) {
    auto w = gbuf::PlaneExrWriter::Open(job.deviationExrPath, g, "deviation");
    if (!w) return w.status();
    devOut = std::move(*w);
  }
  out.machinedPicture = Raster<gbuf::Rgb8>(g, gbuf::Rgb8{});
  cam::DeviationAccumulator devAcc(job.gougeTolMm), scallopAcc(job.gougeTolMm);
  std::vector<cam::GougePixel> gougePx;
  double volume = 0;
  std::vector<float> pairs(static_cast<size_t>(g.nx) * 2);
  const auto t0 = std::chrono::steady_clock::now();
  // From the top strip down: the files are written highest row first.
  for (int s = strips - 1; s >= 0; --s) {
    if (pr) pr("strip " + std::to_string(strips - s) + " of " + std::to_string(strips) + " (rows " +
                   std::to_string(s * stripRows) + " .. " + std::to_string(std::min(g.ny, (s + 1) * stripRows) - 1) +
                   ", halo " + std::to_string(halo) + ")",
               false, 0);
    const auto ts = std::chrono::steady_clock::now();
    const int c0 = s * stripRows, c1 = std::min(g.ny, c0 + stripRows);
    const int a = std::max(0, c0 - halo), b = std::min(g.ny, c1 + halo);
    const gbuf::Grid sg = g.Sub(0, a, g.nx, b - a);  // its extent; coordinates are g's
    const int lo = c0 - a, hi = c1 - a;
    Raster<double> stock0;
    if (saved) {
      stock0 = Raster<double>(sg, gbuf::kNoHit);
      for (int j = a; j < b; ++j) GBUF_RETURN_IF_ERROR(ReadPlaneRow(*saved, g, j, pairs, stock0.row(j - a)));
    } else if (stockMesh) {
      stock0 = std::move(RenderPartRows(*stockMesh, g, a, b - a).depth);
    } else {
      const StockSpec& sp = job.stock;
      stock0 = cam::BoxStockRows(g, a, b - a, sp.box[0], sp.box[1], sp.box[3], sp.box[4], sp.box[5]);
    }
    for (int j = lo; j < hi; ++j)
      for (int i = 0; i < g.nx; ++i) {
        const double z = stock0.at(i, j);
        if (z != gbuf::kNoHit) volume += z - (std::isfinite(floorZ) ? std::min(floorZ, z) : z);
      }
    Raster<double> part;
    if (job.part) {
      part = std::move(RenderPartRows(*job.part, g, a, b - a).depth);
      for (int j = lo; j < hi; ++j)
        for (int i = 0; i < g.nx; ++i) {
          const double zp = part.at(i, j), zs = stock0.at(i, j);
          if (zp == gbuf::kNoHit) continue;
          if (zs == gbuf::kNoHit) ++out.partOutsideStockPixels;
          else if (zs < zp - job.gougeTolMm) ++out.stockBelowPartPixels;
        }
    }
    Raster<double> machined = stock0.Clone();
    Raster<int32_t> owner(sg, -1);
    (*plan)->Sweep(machined, &owner, g, a, lo, hi, job.part ? &part : nullptr);
    auto rowsOf = [&](const Raster<double>& r) {
      Raster<double> core(g.Sub(0, c0, g.nx, c1 - c0), 0.0);
      for (int j = lo; j < hi; ++j) std::copy(r.row(j), r.row(j) + g.nx, core.row(j - lo));
      return core;
    };
    GBUF_RETURN_IF_ERROR((*stockOut)->WriteRows(c0, rowsOf(machined)));
    {
      // Shading looks at a pixel's neighbours: the halo holds them, as the whole grid would.
      const Raster<gbuf::Rgb8> shaded = gbuf::ShadeHeightfield(machined, gbuf::kNoHit);
      for (int j = lo; j < hi; ++j) std::copy(shaded.row(j), shaded.row(j) + g.nx, out.machinedPicture.row(c0 + j - lo));
    }
    if (job.part) {
      Raster<double> dev(sg, std::numeric_limits<double>::quiet_NaN());
      devAcc.Add(machined, part, so.region, lo, hi, g, a, &dev);
      const Raster<int32_t> mask = ScallopMask(owner, stock0, part, job.tools);
      scallopAcc.Add(machined, part, so.region, lo, hi, g, a, nullptr, &mask);
      cam::AppendGougePixels(dev, &owner, lo, hi, g, a, job.gougeTolMm, gougePx);
      GBUF_RETURN_IF_ERROR(devOut->WriteRows(c0, rowsOf(dev)));
    }
    if (pr) pr("", true, std::chrono::duration<double>(std::chrono::steady_clock::now() - ts).count());
  }
  out.timings.emplace_back("simulate", std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
  GBUF_RETURN_IF_ERROR((*stockOut)->Close());
  if (devOut) GBUF_RETURN_IF_ERROR(devOut->Close());
  out.stockVolumeMm3 = volume * g.h * g.h;
  run.sim = (*plan)->Finish();
  if (job.part) {
    run.hasPart = true;
    run.deviation = devAcc.Finish();
    run.scallop = scallopAcc.Finish();
    run.gouges = cam::GougeRegions(std::move(gougePx), g.nx, 50);
    // deviation.png's colours need the range, known now: the two files read back a strip at a time
    // (a row of halo either side for the shading).
    const gbuf::DeviationScale scale = HonestScale(DeviationRange(run.deviation), job.gougeTolMm, run.deviation);
    auto sr = gbuf::PlaneExrReader::Open(job.stockExrPath, "stock");
    if (!sr) return sr.status();
    auto dr = gbuf::PlaneExrReader::Open(job.deviationExrPath, "deviation");
    if (!dr) return dr.status();
    out.deviationPicture = Raster<gbuf::Rgb8>(g, gbuf::Rgb8{});
    for (int c0 = 0; c0 < g.ny; c0 += stripRows) {
      const int c1 = std::min(g.ny, c0 + stripRows), a = std::max(0, c0 - 1), b = std::min(g.ny, c1 + 1);
      const gbuf::Grid sg = g.Sub(0, a, g.nx, b - a);
      Raster<double> z(sg, 0.0), dv(sg, 0.0);
      for (int j = a; j < b; ++j) {
        GBUF_RETURN_IF_ERROR(ReadPlaneRow(**sr, g, j, pairs, z.row(j - a)));
        GBUF_RETURN_IF_ERROR(ReadPlaneRow(**dr, g, j, pairs, dv.row(j - a)));
      }
      const Raster<gbuf::Rgb8> col = gbuf::ColorizeDeviation(dv, scale, &z, gbuf::kNoHit);
      for (int j = c0; j < c1; ++j) std::copy(col.row(j - a), col.row(j - a) + g.nx, out.deviationPicture.row(j));
    }
  }
  run.time = Timed(out, pr, "cycle_time", "planning cycle time (" + job.machine.name + ")",
                   [&] { return cam::PlanCycleTime(run.toolpath, KinematicsOf(job.machine)); });
  return out;
}

}  // namespace

gbuf::Expected<VerifyOutcome> RunVerify(const VerifyJob& job, const ProgressFn& pr) {
  VerifyOutcome out;
  if (job.tools.tools.empty() && !job.tools.fallback)
    return Status(ErrorCode::kInvalidArgument, "--tool SPEC is required (N=SPEC for each tool number)");
  auto zero = ProgramZero(job);
  if (!zero) return zero.status();
  out.programZeroMm = *zero;

  // The stock and its grid.
  Raster<double> stock0;
  double floorZ = -std::numeric_limits<double>::infinity();
  const StockSpec& sp = job.stock;
  if (job.memLimitBytes > 0) {
    // Beyond the budget: the same verification in strips.
    gbuf::Grid g;
    std::optional<Part> stockMesh;
    std::unique_ptr<gbuf::PlaneExrReader> saved;
    if (sp.kind == StockSpec::Kind::kSaved) {
      auto rd = gbuf::PlaneExrReader::Open(sp.path, "stock");
      if (!rd) return rd.status();
      g = (*rd)->grid();
      if (job.pitchMm > 0 && std::fabs(g.h - job.pitchMm) > 1e-9 * job.pitchMm)
        return Status(ErrorCode::kInvalidArgument, "saved stock " + sp.path + " has pitch " + FormatFixed(g.h, 6) +
                                                       " mm; give --pitch " + FormatFixed(g.h, 6) + " or leave it out");
      saved = std::move(*rd);
    } else if (!(job.pitchMm > 0)) {
      return Status(ErrorCode::kInvalidArgument, "--pitch MM is required (> 0)");
    } else if (sp.kind == StockSpec::Kind::kBox) {
      g = gbuf::Grid::Covering(sp.box[0], sp.box[1], sp.box[3], sp.box[4], job.pitchMm);
      floorZ = sp.box[2];
    } else {
      auto m = LoadPart(sp.path, gbuf::Placement{});
      if (!m) return m.status();
      const gbuf::Bbox3 bb = m->stats.bounds;
      g = gbuf::Grid::Covering(bb.min.x(), bb.min.y(), bb.max.x(), bb.max.y(), job.pitchMm);
      floorZ = bb.min.z();
      stockMesh = std::move(*m);
    }
    if (job.stockFloorZ) floorZ = *job.stockFloorZ;
    GBUF_RETURN_IF_ERROR(g.Validate(int64_t{1} << 34));
    const int64_t onePiece = kVerifyFixedBytes + g.size() * kVerifyBytesPerPixel;
    if (onePiece > job.memLimitBytes) {
      auto t = RunVerifyTiled(job, g, floorZ, stockMesh, std::move(saved), onePiece, pr);
      if (t) FinishOutcome(job, *t);
      return t;
    }
  }
  if (sp.kind == StockSpec::Kind::kSaved) {
    auto s = gbuf::ReadPlaneExr(sp.path, "stock");
    if (!s) return s.status();
    if (job.pitchMm > 0 && std::fabs(s->grid().h - job.pitchMm) > 1e-9 * job.pitchMm)
      return Status(ErrorCode::kInvalidArgument, "saved stock " + sp.path + " has pitch " + FormatFixed(s->grid().h, 6) +
                                                     " mm; give --pitch " + FormatFixed(s->grid().h, 6) + " or leave it out");
    stock0 = std::move(s).value();
  } else {
    if (!(job.pitchMm > 0)) return Status(ErrorCode::kInvalidArgument, "--pitch MM is required (> 0)");
    if (sp.kind == StockSpec::Kind::kBox) {
      const gbuf::Grid g = gbuf::Grid::Covering(sp.box[0], sp.box[1], sp.box[3], sp.box[4], job.pitchMm);
      GBUF_RETURN_IF_ERROR(g.Validate());  // the memory budget (memLimitBytes > 0) was checked above
      stock0 = cam::BoxStock(g, sp.box[0], sp.box[1], sp.box[3], sp.box[4], sp.box[5]);
      floorZ = sp.box[2];
    } else {
      auto m = LoadPart(sp.path, gbuf::Placement{});
      if (!m) return m.status();
      // A mesh, CSG or volume stock: its top surface.
      const gbuf::Bbox3 bb = m->stats.bounds;
      const gbuf::Grid g = gbuf::Grid::Covering(bb.min.x(), bb.min.y(), bb.max.x(), bb.max.y(), job.pitchMm);
      GBUF_RETURN_IF_ERROR(g.Validate());  // the memory budget (memLimitBytes > 0) was checked above
      stock0 = std::move(RenderPart(*m, g).depth);
      floorZ = bb.min.z();
    }
  }
  if (job.stockFloorZ) floorZ = *job.stockFloorZ;
  out.grid = stock0.grid();
  out.floorZ = floorZ;
  out.budgetBytes = job.memLimitBytes;
  out.estimatedBytes = kVerifyFixedBytes + out.grid.size() * kVerifyBytesPerPixel;
  {
    double v = 0;
    for (double z : stock0.values())
      if (z != gbuf::kNoHit) v += z - (std::isfinite(floorZ) ? std::min(floorZ, z) : z);
    out.stockVolumeMm3 = v * out.grid.h * out.grid.h;
  }

  Raster<double> partDepth;
  if (job.part) {
    partDepth = Timed(out, pr, "part", "rendering the part on the stock's grid",
                      [&] { return std::move(RenderPart(*job.part, out.grid).depth); });
    for (size_t i = 0; i < partDepth.values().size(); ++i) {
      const double zp = partDepth.values()[i], zs = stock0.values()[i];
      if (zp == gbuf::kNoHit) continue;
      if (zs == gbuf::kNoHit) ++out.partOutsideStockPixels;
      else if (zs < zp - job.gougeTolMm) ++out.stockBelowPartPixels;
    }
  }
  const Raster<double>* part = job.part ? &partDepth : nullptr;

  Raster<double>& machined = out.machined;
  Raster<double>& deviation = out.deviation;
  auto programText = gbuf::ReadFileBytes(job.programPath);
  if (!programText) return programText.status();
  auto run = VerifyProgram(job, job.from, job.programPath, *programText, stock0, part, floorZ, machined, &deviation, pr, out.timings, "", out.programZeroMm);
  if (!run) return run.status();
  out.program = std::move(run).value();

  // Feed control: a new program, written, read back and verified like the first.
  if (job.feedControl) {
    cam::SimOptions so;
    so.arcChordTolMm = job.arcChordTolMm;
    so.rapidMmPerMin = job.machine.rapidMmPerMin;
    so.floorZ = floorZ;
    auto fc = Timed(out, pr, "feed_control", "rescheduling feeds", [&] {
      return cam::ScheduleFeeds(stock0, out.program.toolpath, job.tools, so, *job.feedControl);
    });
    if (!fc) return fc.status();
    const std::string dialectName = !job.dialect.empty() ? job.dialect : job.machine.dialect;
    const postproc::Dialect* d = postproc::FindDialect(dialectName);
    if (!d) return Status(ErrorCode::kInvalidArgument, "unknown dialect '" + dialectName + "'");
    postproc::PostOptions po;
    po.headerComments = {"gbcam " GBCAM_VERSION " verify: " + job.programPath + " with feeds rescheduled for " +
                         (job.feedControl->target == cam::FeedTarget::kRemovalRate
                              ? FormatFixed(job.feedControl->value, 1) + " mm^3/min"
                              : FormatFixed(job.feedControl->value, 4) + " mm chip load")};
    // In the program's own coordinates and work offset, as it came.
    po.originMm = out.programZeroMm;
    po.workOffset = out.program.workOffset;
    auto prog = postproc::WriteProgram(fc->program, *d, po);
    if (!prog) return prog.status();
    out.rescheduledName = "rescheduled" + std::string(dialectName == "linuxcnc" ? ".ngc" : dialectName == "marlin" ? ".gcode" : ".nc");
    out.rescheduledText = prog->Text();
    const std::string& rpath = out.rescheduledName;
    // Dialects that change tools by hand (grbl, Marlin: M0 and a comment) write no T word, so the
    // program read back does not say which tool cuts where; the writer's line -> move map does.
    std::vector<int> toolAt(fc->program.size(), -1);
    for (size_t m = 0, t = 0; m < fc->program.size(); ++m) {
      if (auto* tc = std::get_if<toolpath::ToolChange>(&fc->program.moves()[m])) t = static_cast<size_t>(tc->number) + 1;
      toolAt[m] = static_cast<int>(t) - 1;
    }
    out.feedControl = std::move(fc).value();
    out.feedControl.program = toolpath::Toolpath();
    Raster<double> m2;
    const std::vector<int32_t> moveOfLine = prog->moveOfLine;
    auto restoreTools = [&](const toolpath::Toolpath& read) {
      toolpath::Toolpath tp(read.start());
      int current = -1;
      for (size_t k = 0; k < read.size(); ++k) {
        const int line = read.line(k);
        const int32_t o = line >= 1 && static_cast<size_t>(line) <= moveOfLine.size() ? moveOfLine[static_cast<size_t>(line) - 1] : -1;
        const int tool = o >= 0 && static_cast<size_t>(o) < toolAt.size() ? toolAt[static_cast<size_t>(o)] : current;
        if (tool >= 0 && tool != current) {
          tp.Add(toolpath::ToolChange{tool, ""}, line);
          current = tool;
        }
        if (!std::holds_alternative<toolpath::ToolChange>(read.moves()[k])) tp.Add(read.moves()[k], line);
      }
      return tp;
    };
    auto r2 = VerifyProgram(job, dialectName, rpath, out.rescheduledText, stock0, part, floorZ, m2, nullptr, pr, out.timings,
                            "rescheduled_", out.programZeroMm, restoreTools);
    if (!r2) return r2.status();
    out.rescheduled = std::move(r2).value();
    const cam::FeedControlOptions& o = *job.feedControl;
    for (VerifyRun* r : {&out.program, &*out.rescheduled}) {
      r->adherence = cam::MeasureAdherence(r->sim.moves, o.target, o.value, 0.15);
      // Finer than the schedule: engagement changes inside a move show here.
      Raster<double> s = stock0.Clone();
      cam::SimOptions fine = so;
      fine.trackOwner = false;
      auto f = cam::Simulate(s, cam::SplitFeeds(r->toolpath, 0.25 * o.pieceMm), job.tools, fine);
      if (!f) return f.status();
      r->adherenceFine = cam::MeasureAdherence(f->moves, o.target, o.value, 0.15);
    }
  }

  FinishOutcome(job, out);
  return out;
}

}  // namespace jobs
