// Machine profiles: the post refuses what leaves the envelope or exceeds a limit, naming the move.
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

  Toolpath far = tp;
  far.Add(Feed{{60, 55, 0}, 500});
  auto s = postproc::CheckMachine(far, m);
  EXPECT_EQ(s.code(), gbuf::ErrorCode::kMachineLimit);
  EXPECT_NE(s.message().find("move 2"), std::string::npos) << s.message();
  EXPECT_NE(s.message().find("Y"), std::string::npos) << s.message();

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
  m.minMm[1] = -4.5;  // a half circle of radius 5 below y = 0 reaches y = −5 between its ends
  Toolpath tp({0, 0, 0});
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
  Toolpath ok({0, 0, 0});
  ok.Add(Rapid{{0, 0, 0}});
  ok.Add(a);
  EXPECT_TRUE(postproc::CheckMachine(ok, m).ok());
}

TEST(Machine, ThePostRefusesAProgramThatLeavesTheEnvelope) {
  const postproc::Machine* vf2 = postproc::FindMachine("haas-vf2");
  ASSERT_NE(vf2, nullptr);
  postproc::PostOptions o;
  o.machine = vf2;
  // The sample path goes to Z 25: above the VF-2's Z 0 at the spindle's home.
  auto p = postproc::WriteProgram(samplepath::Plain(), *postproc::FindDialect("haas"), o);
  ASSERT_FALSE(p.ok());
  EXPECT_EQ(p.status().code(), gbuf::ErrorCode::kMachineLimit);
  EXPECT_NE(p.status().message().find("haas-vf2"), std::string::npos);
  EXPECT_NE(postproc::FindMachine("cnc3018"), nullptr);
  EXPECT_EQ(postproc::FindMachine("nope"), nullptr);
}
