// Round trip for every dialect: Toolpath → G-code → reader → Toolpath is the identity within the
// dialect's decimals (over what the dialect can say: PrepareForDialect's vocabulary).
#include <gtest/gtest.h>

#include <cmath>

#include "../compare.h"
#include "postproc/gcode_reader.h"
#include "postproc/gcode_writer.h"
#include "sample_paths.h"

namespace {

// Half a unit of the last written digit: what rounding to the dialect's decimals may move.
cmp::Tolerance DialectTolerance(const postproc::Dialect& d, bool inch) {
  cmp::Tolerance t;
  const double unit = inch ? 25.4 : 1.0;
  t.mm = 0.5 * std::pow(10.0, -(inch ? d.decimalsInch : d.decimalsMm)) * unit * (1 + 1e-9) + 1e-12;
  t.arcCentreMm = t.mm;  // the centre is the held start plus a rounded offset
  t.feed = 0.5 * std::pow(10.0, -d.decimalsFeed) * unit * (1 + 1e-9);
  t.seconds = d.dwell == postproc::DwellWord::kPMillis ? 0.0005 + 1e-12 : 0.5 * std::pow(10.0, -d.decimalsSeconds) + 1e-12;
  t.rCentres = d.arcs == postproc::ArcFormat::kR;
  return t;
}

// grbl and Marlin cannot change tools: their programs stop the spindle and pause for the
// operator (M5, M0), which is what they say instead of a tool change.
toolpath::Toolpath Expressible(const toolpath::Toolpath& tp, const postproc::Dialect& d) {
  if (d.toolChange == postproc::ToolChangeStyle::kM6WithG43) return tp;
  toolpath::Toolpath out(tp.start());
  for (const auto& m : tp.moves()) {
    if (std::holds_alternative<toolpath::ToolChange>(m)) {
      out.Add(toolpath::Spindle{toolpath::SpindleDir::kOff, 0});
      out.Add(toolpath::Stop{false, ""});  // M0: the operator changes the tool
    } else {
      out.Add(m);
    }
  }
  return out;
}

int Pauses(const toolpath::Toolpath& tp) {
  int n = 0;
  for (const auto& m : tp.moves())
    n += std::holds_alternative<toolpath::Stop>(m);
  return n;
}

int ToolChanges(const toolpath::Toolpath& tp) {
  int n = 0;
  for (const auto& m : tp.moves()) n += std::holds_alternative<toolpath::ToolChange>(m);
  return n;
}

void CheckRoundTrip(const toolpath::Toolpath& tp, const postproc::Dialect& d, bool inch, bool expectIdentity) {
  SCOPED_TRACE(d.name + (inch ? " inch" : " mm"));
  postproc::PostOptions po;
  po.inch = inch;
  po.headerComments = {"round trip"};
  auto prog = postproc::WriteProgram(tp, d, po);
  ASSERT_TRUE(prog.ok()) << prog.status().ToString();
  postproc::ReaderOptions ro;
  ro.dialect = &d;
  ro.start = tp.start();
  auto back = postproc::ReadGcode(prog->Text(), d.name + ".nc", ro);
  ASSERT_TRUE(back.ok()) << back.status().ToString() << "\n" << prog->Text();
  // Marlin has no program end word (its M30 deletes a file): the end of the file ends it.
  EXPECT_EQ(back->programEnd, d.programEnd == "M30" || d.programEnd == "M2") << d.name;
  EXPECT_EQ(back->inch, inch);
  // Identity: what was written is the path itself, less the one move in it that rounds to
  // nothing (a 1e-8 mm step, a no-op for any controller).
  if (expectIdentity) {
    EXPECT_EQ(prog->said.path.size(), tp.size() - 1) << d.name;
  }
  cmp::ExpectSame(Expressible(prog->said.path, d), back->toolpath, DialectTolerance(d, inch));
  if (d.toolChange != postproc::ToolChangeStyle::kM6WithG43) {
    EXPECT_EQ(Pauses(back->toolpath), ToolChanges(tp)) << "every tool change waits for the operator";
  }
}

}  // namespace

class RoundTrip : public ::testing::TestWithParam<std::string> {};

TEST_P(RoundTrip, PlainPathIsTheIdentity) {
  const postproc::Dialect& d = *postproc::FindDialect(GetParam());
  CheckRoundTrip(samplepath::Plain(), d, false, true);
}


TEST_P(RoundTrip, RichPathIsWhatTheDialectSays) {
  const postproc::Dialect& d = *postproc::FindDialect(GetParam());
  CheckRoundTrip(samplepath::Rich(), d, false, false);
}

INSTANTIATE_TEST_SUITE_P(EveryDialect, RoundTrip, ::testing::ValuesIn(postproc::DialectNames()),
                         [](const auto& info) { return info.param; });

// Inch output, for every dialect that takes G20 (Marlin's default build does not: its refusal is
// tested in gcode_writer_test).
class RoundTripInch : public ::testing::TestWithParam<std::string> {};

TEST_P(RoundTripInch, PlainPathInInchIsTheIdentity) {
  CheckRoundTrip(samplepath::Plain(), *postproc::FindDialect(GetParam()), true, true);
}

std::vector<std::string> InchDialects() {
  std::vector<std::string> v;
  for (const auto& n : postproc::DialectNames())
    if (postproc::FindDialect(n)->inch) v.push_back(n);
  return v;
}

INSTANTIATE_TEST_SUITE_P(EveryInchDialect, RoundTripInch, ::testing::ValuesIn(InchDialects()),
                         [](const auto& info) { return info.param; });

// Where a dialect has the feature, the rich path survives as itself (not expanded).
TEST(RoundTripFeatures, CyclesAndPlanesSurviveWhereTheDialectHasThem) {
  const toolpath::Toolpath rich = samplepath::Rich();
  for (const char* name : {"linuxcnc", "haas", "mach3"}) {
    const postproc::PostedPath p = postproc::PrepareForDialect(rich, *postproc::FindDialect(name));
    int drills = 0, xz = 0;
    for (const auto& m : p.path.moves()) {
      drills += std::holds_alternative<toolpath::Drill>(m);
      if (auto* a = std::get_if<toolpath::Arc>(&m)) xz += a->plane == toolpath::Plane::kXZ;
    }
    EXPECT_EQ(drills, 5) << name;
    EXPECT_EQ(xz, 2) << name;
  }
}
