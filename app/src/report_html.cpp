// report.html: one self-contained page per job (issue 26) — the pictures embedded as data: URIs,
// the plots as inline SVG, no script or style from outside, so it opens offline and can be mailed.
// Built from report.json's own object (so both say the same) and the runner's per-move loads.
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "gbuf/base/number_format.h"
#include "gbuf/file_io.h"
#include "job_outputs.h"

namespace app {

namespace {

using Json = nlohmann::ordered_json;

std::string Esc(const std::string& s) {
  std::string o;
  for (char c : s) {
    switch (c) {
      case '<': o += "&lt;"; break;
      case '>': o += "&gt;"; break;
      case '&': o += "&amp;"; break;
      case '"': o += "&quot;"; break;
      default: o += c;
    }
  }
  return o;
}

std::string Base64(const std::string& in) {
  static const char* k = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  out.reserve((in.size() + 2) / 3 * 4);
  size_t i = 0;
  for (; i + 2 < in.size(); i += 3) {
    const uint32_t v = (uint8_t(in[i]) << 16) | (uint8_t(in[i + 1]) << 8) | uint8_t(in[i + 2]);
    out += k[v >> 18], out += k[(v >> 12) & 63], out += k[(v >> 6) & 63], out += k[v & 63];
  }
  if (i + 1 == in.size()) {
    const uint32_t v = uint8_t(in[i]) << 16;
    out += k[v >> 18], out += k[(v >> 12) & 63], out += "==";
  } else if (i + 2 == in.size()) {
    const uint32_t v = (uint8_t(in[i]) << 16) | (uint8_t(in[i + 1]) << 8);
    out += k[v >> 18], out += k[(v >> 12) & 63], out += k[(v >> 6) & 63], out += '=';
  }
  return out;
}

std::string F(double v, int d = 3) { return std::isfinite(v) ? gbuf::FormatFixed(v, d) : "&ndash;"; }

std::string JF(const Json& v, int d = 3) {
  if (v.is_number()) return F(v.get<double>(), d);
  if (v.is_null()) return "&ndash;";
  if (v.is_string()) return Esc(v.get<std::string>());
  return Esc(v.dump());
}

// A picture written by the run, embedded (nothing when it is not there).
std::string Picture(const Outputs& files, const std::string& role, const std::string& caption) {
  const std::string path = RoleOf(files, role);
  if (path.empty()) return "";
  auto bytes = gbuf::ReadFileBytes(path);
  if (!bytes) return "";
  return "<figure><img alt=\"" + Esc(caption) + "\" src=\"data:image/png;base64," + Base64(*bytes) + "\"><figcaption>" +
         Esc(caption) + "</figcaption></figure>\n";
}

// Axes and a polyline plot: x along the program, up to two series on their own y scales.
struct Series {
  std::vector<double> y;
  std::string name, color;
};

std::string LinePlot(const std::vector<double>& x, const std::vector<Series>& series, const std::string& xLabel,
                     const std::string& title) {
  const double W = 760, H = 240, L = 60, R = 70, T = 24, B = 36;
  std::string s = "<svg xmlns=\"http://www.w3.org/2000/svg\" viewBox=\"0 0 760 240\" width=\"760\" height=\"240\" role=\"img\">";
  s += "<title>" + Esc(title) + "</title><rect x=\"0\" y=\"0\" width=\"760\" height=\"240\" fill=\"#fff\"/>";
  if (x.size() < 2) return s + "<text x=\"20\" y=\"120\">no moves</text></svg>";
  const double x0 = x.front(), x1 = std::max(x.back(), x0 + 1e-9);
  s += "<rect x=\"" + F(L, 0) + "\" y=\"" + F(T, 0) + "\" width=\"" + F(W - L - R, 0) + "\" height=\"" + F(H - T - B, 0) +
       "\" fill=\"none\" stroke=\"#888\"/>";
  for (size_t k = 0; k < series.size(); ++k) {
    const Series& se = series[k];
    double ymax = 0;
    for (double v : se.y) ymax = std::max(ymax, std::isfinite(v) ? v : 0);
    if (!(ymax > 0)) ymax = 1;
    std::string pts;
    // At most ~2000 points: every n-th move's maximum over its bucket, so a spike stays visible.
    const size_t n = std::max<size_t>(1, x.size() / 2000);
    for (size_t i = 0; i < x.size(); i += n) {
      double v = 0;
      for (size_t q = i; q < std::min(x.size(), i + n); ++q) v = std::max(v, se.y[q]);
      const double px = L + (x[i] - x0) / (x1 - x0) * (W - L - R), py = H - B - v / ymax * (H - T - B);
      pts += F(px, 1) + "," + F(py, 1) + " ";
    }
    s += "<polyline fill=\"none\" stroke=\"" + se.color + "\" stroke-width=\"1\" points=\"" + pts + "\"/>";
    const double ax = k == 0 ? L - 4 : W - R + 4;
    const char* anchor = k == 0 ? "end" : "start";
    s += "<text x=\"" + F(ax, 0) + "\" y=\"" + F(T + 10, 0) + "\" font-size=\"11\" text-anchor=\"" + anchor + "\" fill=\"" + se.color +
         "\">" + F(ymax, ymax < 10 ? 2 : 0) + "</text>";
    s += "<text x=\"" + F(ax, 0) + "\" y=\"" + F(H - B, 0) + "\" font-size=\"11\" text-anchor=\"" + anchor + "\" fill=\"" + se.color +
         "\">0</text>";
    s += "<text x=\"" + F(k == 0 ? L : W - R, 0) + "\" y=\"14\" font-size=\"12\" text-anchor=\"" + (k == 0 ? "start" : "end") +
         "\" fill=\"" + se.color + "\">" + Esc(se.name) + "</text>";
  }
  s += "<text x=\"" + F(L, 0) + "\" y=\"" + F(H - 10, 0) + "\" font-size=\"11\">0</text>";
  s += "<text x=\"" + F(W - R, 0) + "\" y=\"" + F(H - 10, 0) + "\" font-size=\"11\" text-anchor=\"end\">" + F(x1, 0) + "</text>";
  s += "<text x=\"" + F(W / 2, 0) + "\" y=\"" + F(H - 10, 0) + "\" font-size=\"11\" text-anchor=\"middle\">" + Esc(xLabel) + "</text>";
  return s + "</svg>\n";
}

// Deviation histogram: bins of equal width over [min, max] of the compared pixels, counts on a
// log scale (a few gouged pixels beside millions of good ones must show).
std::string Histogram(const gbuf::Raster<double>& dev, double gougeTolMm) {
  std::vector<double> v;
  for (double d : dev.values())
    if (std::isfinite(d)) v.push_back(d);
  std::string s = "<svg xmlns=\"http://www.w3.org/2000/svg\" viewBox=\"0 0 760 240\" width=\"760\" height=\"240\" role=\"img\">"
                  "<title>deviation histogram</title><rect x=\"0\" y=\"0\" width=\"760\" height=\"240\" fill=\"#fff\"/>";
  if (v.empty()) return s + "<text x=\"20\" y=\"120\">no pixel compared</text></svg>\n";
  const auto [mn, mx] = std::minmax_element(v.begin(), v.end());
  const double lo = *mn, hi = std::max(*mx, lo + 1e-9);
  constexpr int kBins = 60;
  std::vector<int64_t> c(kBins, 0);
  for (double d : v) c[std::min(kBins - 1, static_cast<int>((d - lo) / (hi - lo) * kBins))]++;
  const double cmax = std::log10(1.0 + static_cast<double>(*std::max_element(c.begin(), c.end())));
  const double L = 60, R = 20, T = 20, B = 40, W = 760, H = 240, bw = (W - L - R) / kBins;
  for (int b = 0; b < kBins; ++b) {
    if (c[b] == 0) continue;
    const double hgt = std::log10(1.0 + static_cast<double>(c[b])) / cmax * (H - T - B);
    const double centre = lo + (b + 0.5) * (hi - lo) / kBins;
    const char* col = centre < -gougeTolMm ? "#c0392b" : centre > gougeTolMm ? "#2e6cc0" : "#7a7a7a";
    s += "<rect x=\"" + F(L + b * bw, 1) + "\" y=\"" + F(H - B - hgt, 1) + "\" width=\"" + F(bw - 1, 1) + "\" height=\"" + F(hgt, 1) +
         "\" fill=\"" + col + "\"><title>" + F(lo + b * (hi - lo) / kBins, 4) + " .. " + F(lo + (b + 1) * (hi - lo) / kBins, 4) +
         " mm: " + std::to_string(c[b]) + " px</title></rect>";
  }
  s += "<line x1=\"" + F(L, 0) + "\" y1=\"" + F(H - B, 0) + "\" x2=\"" + F(W - R, 0) + "\" y2=\"" + F(H - B, 0) + "\" stroke=\"#888\"/>";
  s += "<text x=\"" + F(L, 0) + "\" y=\"" + F(H - 22, 0) + "\" font-size=\"11\">" + F(lo, 4) + "</text>";
  s += "<text x=\"" + F(W - R, 0) + "\" y=\"" + F(H - 22, 0) + "\" font-size=\"11\" text-anchor=\"end\">" + F(hi, 4) + "</text>";
  s += "<text x=\"" + F(W / 2, 0) + "\" y=\"" + F(H - 6, 0) + "\" font-size=\"11\" text-anchor=\"middle\">machined &minus; part, mm "
       "(red: gouge beyond the tolerance, blue: material left; pixel counts on a log scale)</text>";
  s += "<text x=\"" + F(L - 4, 0) + "\" y=\"" + F(T + 10, 0) + "\" font-size=\"11\" text-anchor=\"end\">" +
       std::to_string(*std::max_element(c.begin(), c.end())) + "</text>";
  return s + "</svg>\n";
}

// Time per operation: one bar each, planned cycle time.
std::string TimeBars(const Json& ops) {
  const double W = 760, rowH = 26, L = 200, R = 90;
  const double H = 20 + rowH * static_cast<double>(ops.size());
  std::string s = "<svg xmlns=\"http://www.w3.org/2000/svg\" viewBox=\"0 0 760 " + F(H, 0) + "\" width=\"760\" height=\"" + F(H, 0) +
                  "\" role=\"img\"><title>time per operation</title><rect x=\"0\" y=\"0\" width=\"760\" height=\"" + F(H, 0) + "\" fill=\"#fff\"/>";
  double tmax = 1e-9;
  for (const auto& o : ops) tmax = std::max(tmax, o.value("time_s", 0.0));
  for (size_t k = 0; k < ops.size(); ++k) {
    const double t = ops[k].value("time_s", 0.0), y = 10 + rowH * static_cast<double>(k);
    s += "<text x=\"" + F(L - 6, 0) + "\" y=\"" + F(y + 16, 0) + "\" font-size=\"12\" text-anchor=\"end\">" +
         Esc(std::to_string(k + 1) + " " + ops[k].value("name", std::string())) + "</text>";
    s += "<rect x=\"" + F(L, 0) + "\" y=\"" + F(y + 4, 0) + "\" width=\"" + F(std::max(1.0, t / tmax * (W - L - R)), 1) +
         "\" height=\"16\" fill=\"" + (ops[k]["verification"].value("passed", true) ? "#3c8d5a" : "#c0392b") + "\"/>";
    s += "<text x=\"" + F(L + t / tmax * (W - L - R) + 6, 0) + "\" y=\"" + F(y + 16, 0) + "\" font-size=\"12\">" + F(t, 1) + " s</text>";
  }
  return s + "</svg>\n";
}

}  // namespace

std::string JobReportHtml(const jobs::JobResult& r, const Outputs& files, const std::string& reportJson) {
  const Json j = Json::parse(reportJson, nullptr, false);
  std::string h =
      "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
      "<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">"
      "<title>gbcam report: " + Esc(j.value("job", Json::object()).value("name", std::string())) + "</title>\n<style>"
      "body{font:14px/1.4 system-ui,sans-serif;margin:24px;color:#222;max-width:1200px}"
      "h1{font-size:22px}h2{font-size:18px;margin-top:28px;border-bottom:1px solid #ccc}"
      "table{border-collapse:collapse;margin:8px 0}td,th{border:1px solid #ccc;padding:3px 8px;text-align:left;vertical-align:top}"
      "th{background:#f2f2f2}.pass{color:#1e7b3a;font-weight:bold}.fail{color:#b3261e;font-weight:bold}"
      "figure{display:inline-block;margin:6px;vertical-align:top}figure img{max-width:560px;border:1px solid #ccc}"
      "figcaption{font-size:12px;color:#555}.warn{color:#8a5a00}"
      "</style></head><body>\n";
  if (j.is_discarded()) return h + "<p>report.json could not be read back</p></body></html>\n";
  const Json& job = j["job"];
  const Json& part = j["part"];
  const Json& total = j["total"];
  const bool passed = total.value("passed", false);
  h += "<h1>gbcam " + JF(j["gbcam_version"]) + " &mdash; job " + JF(job["name"]) + "</h1>\n";
  h += "<p>Verdict: <span class=\"" + std::string(passed ? "pass\">PASSED" : "fail\">FAILED") + "</span> &middot; cycle time " +
       JF(total["time_s"], 1) + " s planned (" + JF(j["toolpath"]["naive_time_s"], 1) + " s at the programmed feeds) &middot; " +
       JF(total["moves"], 0) + " moves &middot; " + JF(j["toolpath"]["length_mm"], 0) + " mm cutting</p>\n";
  h += "<table><tr><th>part</th><td>" + JF(part["source"]) + " (" + JF(part["kind"]) + ", " + JF(part["format"]) + ")</td></tr>";
  h += "<tr><th>triangles</th><td>" + (part["triangles"].is_null() ? std::string("&ndash; ") + JF(part.value("triangles_why", Json(""))) : JF(part["triangles"], 0)) + "</td></tr>";
  h += "<tr><th>job file</th><td>" + JF(job["file"]) + "</td></tr><tr><th>dialect, machine</th><td>" + JF(job["dialect"]) + ", " +
       JF(job["machine"]) + "</td></tr><tr><th>pitch, verification pitch</th><td>" + JF(job["pitch_mm"], 4) + " mm, " +
       JF(job["verify_pitch_mm"], 4) + " mm</td></tr><tr><th>tolerances</th><td>chord " + JF(job["chord_tolerance_mm"], 4) +
       " mm, simplify " + JF(job["simplify_tolerance_mm"], 4) + " mm, arcs " + JF(job["arc_tolerance_mm"], 4) + " mm</td></tr></table>\n";

  // Warnings: the run's and the part's.
  std::vector<std::string> warns;
  for (const auto& w : j.value("warnings", Json::array())) warns.push_back(w.get<std::string>());
  for (const auto& w : part.value("warnings", Json::array())) warns.push_back("part: " + w.get<std::string>());
  h += "<h2>Warnings</h2>\n";
  if (warns.empty()) h += "<p>none</p>\n";
  else {
    h += "<ul>";
    for (const auto& w : warns) h += "<li class=\"warn\">" + Esc(w) + "</li>";
    h += "</ul>\n";
  }

  h += "<h2>Operations</h2>\n<table><tr><th>#</th><th>name</th><th>strategy</th><th>CL</th><th>moves</th><th>time</th>"
       "<th>max gouge</th><th>leftover p95</th><th>verdict</th><th>why</th></tr>\n";
  const Json& ops = j["operations"];
  for (size_t k = 0; k < ops.size(); ++k) {
    const Json& o = ops[k];
    const Json& v = o["verification"];
    const bool ok = v.value("passed", false);
    std::string why;
    for (const auto& w : v.value("why", Json::array())) why += (why.empty() ? "" : "<br>") + Esc(w.get<std::string>());
    if (why.empty()) {
      why = ok ? "no gouge beyond " + JF(v["gouge_tolerance_mm"], 4) + " mm, no collision" : "";
      if (v.contains("flats")) why += ", flats within " + JF(v["flats"]["allowed_mm"], 4) + " mm";
    }
    h += "<tr><td>" + std::to_string(k + 1) + "</td><td>" + JF(o["name"]) + "</td><td>" + JF(o["strategy"]) + "</td><td>" +
         JF(o["cl"]["kind"]) + "</td><td>" + JF(o["moves"], 0) + "</td><td>" + JF(o["time_s"], 1) + " s</td><td>" +
         JF(v["max_gouge_mm"], 4) + " mm</td><td>" + JF(v["p95_leftover_mm"], 4) + " mm</td><td class=\"" + (ok ? "pass\">passed" : "fail\">FAILED") +
         "</td><td>" + why + "</td></tr>\n";
  }
  h += "</table>\n<h2>Tools</h2>\n<table><tr><th>T</th><th>spec</th><th>diameter</th><th>flutes (length)</th><th>shank</th>"
       "<th>reach</th><th>holder</th><th>feed</th><th>plunge</th><th>rpm</th><th>stepover</th><th>used by</th></tr>\n";
  for (const auto& o : ops) {
    const Json& t = o["tool"];
    const Json& p = o["parameters"];
    h += "<tr><td>" + JF(t["number"], 0) + "</td><td><code>" + JF(t["spec"]) + "</code></td><td>" + JF(t["diameter_mm"]) +
         " mm</td><td>" + JF(t["flute_length_mm"]) + " mm</td><td>" + JF(t["shank_diameter_mm"]) + " mm</td><td>" +
         JF(t["reach_mm"]) + " mm</td><td>" + JF(t["holder_diameter_mm"]) + " mm</td><td>" + JF(p["feed_mm_min"], 0) +
         " mm/min</td><td>" + JF(p["plunge_mm_min"], 0) + " mm/min</td><td>" + JF(p["rpm"], 0) + "</td><td>" +
         JF(p["stepover_mm"]) + " mm</td><td>" + JF(o["name"]) + "</td></tr>\n";
  }
  h += "</table>\n";

  h += "<h2>Time per operation</h2>\n" + TimeBars(ops);
  // Load and feed along the program: every move of every operation in order, x = cutting time.
  {
    std::vector<double> x, feed, mrr;
    double t = 0;
    for (const auto& o : r.ops)
      for (const auto& m : o.loads) {
        if (m.rapid) continue;  // rapids have no programmed feed: the plot runs along the cutting time
        t += m.timeS;
        x.push_back(t);
        feed.push_back(m.feedMmPerMin);
        mrr.push_back(m.mrrMm3PerMin);
      }
    h += "<h2>Load and feed along the program</h2>\n" +
         LinePlot(x, {{mrr, "removal rate, mm^3/min", "#c0392b"}, {feed, "programmed feed, mm/min", "#2e6cc0"}},
                  "cutting time along the program at the programmed feeds (rapids left out), s", "load and feed");
  }
  h += "<h2>Deviation</h2>\n<p>After every operation, on the verification grid: max gouge " + JF(j["verification"]["max_gouge_mm"], 4) +
       " mm, leftover max " + JF(j["verification"]["max_leftover_mm"], 4) + " / p95 " + JF(j["verification"]["p95_leftover_mm"], 4) +
       " mm; the pictures' colours span &plusmn;" + JF(j["verification"]["deviation_picture_range_mm"], 4) +
       " mm (beyond it they saturate; the legends give the true extremes).</p>\n";
  if (!r.deviation.empty()) h += Histogram(r.deviation, r.gougeTolMm);
  const Json& acc = j["accuracy"]["cl_vs_exact_drop_cutter"];
  h += "<p>CL against exact drop-cutter: " +
       (acc.value("samples", 0) > 0 ? "above by max " + JF(acc["above_max_mm"], 4) + " mm, below by max " + JF(acc["below_max_mm"], 5) +
                                          " mm (" + JF(acc["samples"], 0) + " points)"
                                    : "not run: " + JF(acc.value("not_run", Json("")))) +
       "</p>\n";

  h += "<h2>Pictures</h2>\n<div>";
  h += Picture(files, "drawing_part_iso_png", "the part (line drawing)");
  h += Picture(files, "drawing_deviation_png", "machined surface: deviation, contours and the tool path");
  h += Picture(files, "drawing_machined_iso_png", "the machined stock, deviation colours");
  h += Picture(files, "drawing_contours_png", "the part: topographic map");
  h += Picture(files, "deviation_png", "deviation after every operation (top view)");
  for (const auto& o : r.ops) h += Picture(files, o.tag + "-deviation_png", "after operation " + o.name);
  h += "</div>\n<h2>Files</h2>\n<table>";
  for (const auto& [role, path] : files.files) h += "<tr><td>" + Esc(role) + "</td><td>" + Esc(path) + "</td></tr>";
  h += "</table>\n";
  // The page checks itself: how many pictures decoded (read by the test and shown to people).
  h += "<p id=\"pictures\">pictures: checking</p>\n<script>\n"
       "window.addEventListener('load', function () {\n"
       "  var imgs = document.images, ok = 0;\n"
       "  for (var i = 0; i < imgs.length; ++i) if (imgs[i].complete && imgs[i].naturalWidth > 0) ++ok;\n"
       "  document.getElementById('pictures').textContent = 'pictures: ' + ok + ' of ' + imgs.length + ' shown';\n"
       "  document.title = document.title + ' [' + ok + '/' + imgs.length + ' pictures]';\n"
       "});\n</script>\n</body></html>\n";
  return h;
}

}  // namespace app
