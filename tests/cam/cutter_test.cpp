// Cutter profiles: closed forms, the sphere offset against a brute-force Minkowski sum, and the
// tool-spec parser's errors.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "cam/cutter.h"

using cam::Profile;

TEST(Profile, FlatAndBallHeights) {
  const Profile f = Profile::Flat(3), b = Profile::Ball(3);
  for (double rho : {0.0, 0.5, 1.7, 2.999, 3.0}) {
    EXPECT_EQ(f.Height(rho), 0.0);
    EXPECT_NEAR(b.Height(rho), 3 - std::sqrt(9 - rho * rho), 1e-15);
  }
  EXPECT_TRUE(std::isinf(f.Height(3.0001)));
  EXPECT_TRUE(std::isinf(b.Height(3.0001)));
}

TEST(Profile, RhoAtSlopeIsTheTangentRadius) {
  const Profile b = Profile::Ball(2), f = Profile::Flat(2);
  for (double m : {0.0, 0.1, 1.0, 5.0, 100.0}) {
    EXPECT_NEAR(b.RhoAtSlope(m), 2 * m / std::sqrt(1 + m * m), 1e-14);
    EXPECT_EQ(f.RhoAtSlope(m), m == 0 ? 0.0 : 2.0);
  }
  const Profile bull = Profile::Bull(3, 1);
  EXPECT_EQ(bull.RhoAtSlope(0), 0.0);
  EXPECT_NEAR(bull.RhoAtSlope(1.0), 2 + 1 / std::sqrt(2.0), 1e-14);
}

TEST(Profile, OffsetBallIsABiggerBallAroundTheSameCentre) {
  const double R = 3, s = 0.4;
  const Profile o = Profile::Ball(R).Offset(s);
  EXPECT_DOUBLE_EQ(o.radius(), R + s);
  EXPECT_TRUE(o.IsAxisArc());
  for (double rho = 0; rho <= R + s; rho += 0.01)
    EXPECT_NEAR(o.Height(rho), R - std::sqrt((R + s) * (R + s) - rho * rho), 1e-12) << rho;
  EXPECT_NEAR(o.TipHeight(), -s, 1e-15);
}

TEST(Profile, OffsetFlatIsABullNoseShiftedDown) {
  const double R = 2, s = 0.5;
  const Profile o = Profile::Flat(R).Offset(s);
  EXPECT_DOUBLE_EQ(o.radius(), R + s);
  for (double rho = 0; rho <= R + s; rho += 0.005) {
    const double want = rho <= R ? -s : -std::sqrt(s * s - (rho - R) * (rho - R));
    EXPECT_NEAR(o.Height(rho), want, 1e-12) << rho;
  }
}

// The meridian section of (tool ⊕ ball of radius s) is the 2-D Minkowski sum of the tool's
// section with a disc (the nearest point of a convex solid of revolution lies in the same
// meridian plane). Brute force: the lower envelope of discs centred on a dense sampling of the
// profile, mirrored to ρ < 0, plus the vertical side above ρ = ±R.
TEST(Profile, OffsetMatchesBruteForceMinkowskiSum) {
  const double s = 0.3;
  for (const Profile& p : {Profile::Bull(3, 0.8), Profile::Vee(3, 90, 0.5), Profile::TaperBall(3, 10, 1.0),
                           Profile::Ball(2.5), Profile::Flat(1.5)}) {
    const Profile o = p.Offset(s);
    const double R = p.radius();
    const int n = 200000;
    for (double rho = 0; rho <= R + s - 1e-9; rho += (R + s) / 97) {
      double best = INFINITY;
      for (int k = -n; k <= n; ++k) {
        const double r2 = R * k / n;
        const double d = rho - r2;
        if (std::fabs(d) > s) continue;
        best = std::min(best, p.Height(std::fabs(r2)) - std::sqrt(s * s - d * d));
      }
      // Dense sampling at spacing R/n: the envelope is within (R/n)·(max slope) of the truth.
      EXPECT_NEAR(o.Height(rho), best, 1e-4) << "rho " << rho;
      EXPECT_LE(o.Height(rho), best + 1e-12) << "the exact envelope is never above a sampled one";
    }
  }
}

TEST(ParseToolSpec, AcceptsFlatAndBall) {
  auto b = cam::ParseToolSpec("ball:6");
  ASSERT_TRUE(b.ok());
  EXPECT_EQ(b->kind, cam::CutterKind::kBall);
  EXPECT_EQ(b->diameterMm, 6);
  // Every tool has flutes of a length and a holder (3 x D, max(32 mm, 3 x D)); the reach is auto
  // until the stock is known (WithReach).
  EXPECT_EQ(b->Spec(), "ball:6,flute=18,holder=32");
  EXPECT_EQ(b->fluteLengthMm, 18);
  EXPECT_EQ(b->holderDiameterMm, 32);
  EXPECT_TRUE(b->ReachAuto());
  EXPECT_TRUE(b->HasShank());
  EXPECT_FALSE(b->HasHolder());  // not until the reach is known
  const cam::Cutter placed = cam::WithReach(*b, 80, 5);
  EXPECT_EQ(placed.reachMm, 85);  // the holder clears an 80 mm stock by the clearance
  EXPECT_TRUE(placed.HasHolder());
  EXPECT_EQ(cam::WithReach(*cam::ParseToolSpec("ball:6,reach=40"), 80, 5).reachMm, 40);  // a given reach stays
  EXPECT_EQ(cam::WithReach(*b, 2, 5).reachMm, 18);  // never below the flutes
  auto f = cam::ParseToolSpec("flat:3.175");
  ASSERT_TRUE(f.ok());
  EXPECT_EQ(f->radius(), 1.5875);
}

// Every kind and option, and Spec() reads back as the same tool.
TEST(ParseToolSpec, EveryKindRoundTrips) {
  for (const char* spec : {"bull:10:1", "vee:6:90", "vee:6:60:0.2", "taperball:6:5:1", "flat:6,flutes=4,flute=18,shank=6,reach=30,holder=25"}) {
    auto c = cam::ParseToolSpec(spec);
    ASSERT_TRUE(c.ok()) << spec << ": " << c.status().ToString();
    auto again = cam::ParseToolSpec(c->Spec());
    ASSERT_TRUE(again.ok()) << c->Spec();
    EXPECT_EQ(again->Spec(), c->Spec());
    for (double rho = 0; rho <= c->radius(); rho += 0.25) EXPECT_EQ(again->profile.Height(rho), c->profile.Height(rho)) << spec;
  }
  auto b = cam::ParseToolSpec("bull:10:1");
  EXPECT_NEAR(b->profile.Height(4), 0, 1e-12);
  EXPECT_NEAR(b->profile.Height(5), 1, 1e-12);  // the corner's top
  auto v = cam::ParseToolSpec("vee:6:90");
  EXPECT_NEAR(v->profile.Height(2), 2, 1e-12);  // 90° included: 45° per side
  auto h = cam::ParseToolSpec("flat:6,flutes=4,flute=18,shank=8,reach=30,holder=25");
  EXPECT_EQ(h->flutes, 4);
  EXPECT_EQ(h->fluteLengthMm, 18);
  EXPECT_EQ(h->shankRadius(), 4);
  EXPECT_TRUE(h->HasShank() && h->HasHolder());
  // A reach shorter than the default flutes shortens them (the tool is that long).
  EXPECT_EQ(cam::ParseToolSpec("ball:6,reach=12")->fluteLengthMm, 12);
}

TEST(ParseToolSpec, RejectsWithTheReason) {
  struct C {
    const char* spec;
    gbuf::ErrorCode code;
  };
  for (const C& c : {C{"ball", gbuf::ErrorCode::kUnknownTool}, C{"ball:", gbuf::ErrorCode::kUnknownTool},
                     C{"ball:six", gbuf::ErrorCode::kUnknownTool}, C{"ball:6:2", gbuf::ErrorCode::kUnknownTool},
                     C{"ball:-1", gbuf::ErrorCode::kInvalidArgument}, C{"ball:0", gbuf::ErrorCode::kInvalidArgument},
                     C{"ball:nan", gbuf::ErrorCode::kInvalidArgument}, C{"drill:3", gbuf::ErrorCode::kUnknownTool},
                     C{"foo:1:2:3:4", gbuf::ErrorCode::kUnknownTool}, C{"bull:6:1:2:3:4:5", gbuf::ErrorCode::kUnknownTool},
                     C{"bull:6:3", gbuf::ErrorCode::kInvalidArgument}, C{"vee:6:200", gbuf::ErrorCode::kInvalidArgument},
                     C{"ball:6,flutes=2.5", gbuf::ErrorCode::kInvalidArgument}, C{"ball:6,color=3", gbuf::ErrorCode::kUnknownTool},
                     C{"ball:6,flute=20,reach=10", gbuf::ErrorCode::kInvalidArgument}, C{"ball:6,flute", gbuf::ErrorCode::kUnknownTool}}) {
    auto r = cam::ParseToolSpec(c.spec);
    ASSERT_FALSE(r.ok()) << c.spec;
    EXPECT_EQ(r.status().code(), c.code) << c.spec << ": " << r.status().ToString();
    EXPECT_NE(r.status().message().find(c.spec), std::string::npos) << r.status().message();
  }
}
