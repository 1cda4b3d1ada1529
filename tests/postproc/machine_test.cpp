// Machine profiles: the post refuses what cannot fit the travel or exceeds a limit, naming the
// move. Program coordinates are work coordinates (G54..): the travel limits the range each axis
// spans, wherever the work offset puts it.
#include <gtest/gtest.h>

#include "postproc/gcode_writer.h"
#include "postproc/machine.h"
#include "sample_paths.h"

using namespace toolpath;

TEST(Machine, EnvelopeFeedAndSpindleLimitsNameTheMove) {
  postproc::Machine m;
  m.name = "test";
  m.minMm[0] = 0, m.maxMm[0] = 100;
  m.minMm[1] = 0, m.maxMm[1] = 50;
  m.minMm[2] = -20, m.maxMm[2] = 30;
  m.maxFeedMmPerMin = 1000;
  m.maxRpm = 10000;
  Toolpath tp({10, 10, 20});
  tp.Add(Rapid{{10, 10, 20}});
  tp.Add(Feed{{60, 10, 0}, 500});
  EXPECT_TRUE(postproc::CheckMachine(tp, m).ok());

  Toolpath shifted = tp;  // Y 10 .. 55 spans 45 mm of the 50: a work offset fits it
  shifted.Add(Feed{{60, 55, 0}, 500});
  EXPECT_TRUE(postproc::CheckMachine(shifted, m).ok());
  Toolpath far = tp;  // Y 10 .. 61 spans 51 mm: no offset fits it
  far.Add(Feed{{60, 61, 0}, 500});
  auto s = postproc::CheckMachine(far, m);
  EXPECT_EQ(s.code(), gbuf::ErrorCode::kMachineLimit);
  EXPECT_NE(s.message().find("move 2"), std::string::npos) << s.message();
  EXPECT_NE(s.message().find("spans Y 10 .. 61 mm (51 mm)"), std::string::npos) << s.message();
  Toolpath deep = tp;  // Z 20 .. -31 spans 51 mm of the 50
  deep.Add(Feed{{60, 10, -31}, 500});
  EXPECT_NE(postproc::CheckMachine(deep, m).message().find(" Z "), std::string::npos);

  Toolpath fast = tp;
  fast.Add(Feed{{70, 10, 0}, 1500});
  EXPECT_NE(postproc::CheckMachine(fast, m).message().find("1500"), std::string::npos);

  Toolpath spin = tp;
  spin.Add(Spindle{SpindleDir::kCw, 24000});
  EXPECT_EQ(postproc::CheckMachine(spin, m).code(), gbuf::ErrorCode::kMachineLimit);
}

TEST(Machine, ArcsAreCheckedAtTheirTrueExtremes) {
  postproc::Machine m;
  m.name = "test";
  m.minMm[1] = 0, m.maxMm[1] = 5.5;  // 5.5 mm of Y travel
  // From y = 1 to (0,0), then a half circle of radius 5 about (5,0): counter-clockwise it reaches
  // y = −5 between its ends (span −5 .. 1: 6 mm), clockwise y = +5 (span 0 .. 5: 5 mm).
  Toolpath tp({0, 1, 0});
  tp.Add(Rapid{{0, 1, 0}});
  tp.Add(Rapid{{0, 0, 0}});
  Arc a;
  a.to = {10, 0, 0};
  a.center = {5, 0, 0};
  a.clockwise = false;  // from (0,0) counter-clockwise about (5,0): through (5, −5)
  a.feedMmPerMin = 100;
  tp.Add(a);
  auto s = postproc::CheckMachine(tp, m);
  EXPECT_EQ(s.code(), gbuf::ErrorCode::kMachineLimit) << "the arc's lowest point is outside";
  a.clockwise = true;  // through (5, +5): inside
  Toolpath ok({0, 1, 0});
  ok.Add(Rapid{{0, 1, 0}});
  ok.Add(Rapid{{0, 0, 0}});
  ok.Add(a);
  EXPECT_TRUE(postproc::CheckMachine(ok, m).ok());
}

TEST(Machine, ThePostRefusesAProgramThatLeavesTheEnvelope) {
  const postproc::Machine* vf2 = postproc::FindMachine("haas-vf2");
  ASSERT_NE(vf2, nullptr);
  postproc::PostOptions o;
  o.machine = vf2;
  // The sample path runs the spindle at 12000 rpm: above the VF-2's 8100.
  auto p = postproc::WriteProgram(samplepath::Plain(), *postproc::FindDialect("haas"), o);
  ASSERT_FALSE(p.ok());
  EXPECT_EQ(p.status().code(), gbuf::ErrorCode::kMachineLimit);
  EXPECT_NE(p.status().message().find("haas-vf2"), std::string::npos);
  EXPECT_NE(postproc::FindMachine("cnc3018"), nullptr);
  EXPECT_EQ(postproc::FindMachine("nope"), nullptr);
}
