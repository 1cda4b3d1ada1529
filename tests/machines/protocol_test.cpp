// grbl's message formats, taken from its interface document (gnea/grbl doc/markdown/
// interface.md), and the target strings of the command line.
#include <gtest/gtest.h>

#include "machines/grbl.h"
#include "machines/link.h"
#include "machines/streamer.h"

using namespace machines;

TEST(GrblProtocol, StatusReportsAsTheInterfaceDocumentShowsThem) {
  // interface.md: "<Idle|MPos:0.000,0.000,0.000|F:0.0>" (the v1.1 example) ...
  Reply r = ParseReply("<Idle|MPos:0.000,0.000,0.000|F:0.0>");
  ASSERT_EQ(r.kind, ReplyKind::kStatus);
  EXPECT_EQ(r.status.state, GrblState::kIdle);
  EXPECT_TRUE(r.status.machinePos);
  EXPECT_TRUE(r.status.hasFeed);
  EXPECT_EQ(r.status.spindleRpm, -1);  // F: only, no spindle field
  // ... the fields its text describes, each once.
  r = ParseReply("<Hold:1|WPos:-2.500,0.000,11.000|Bf:15,128|Ln:99999|FS:500,8000|WCO:0.000,1.551,5.664|Pn:XYZPDHRS>");
  ASSERT_EQ(r.kind, ReplyKind::kStatus);
  const StatusReport& s = r.status;
  EXPECT_EQ(s.state, GrblState::kHold);
  EXPECT_EQ(s.subState, 1);
  EXPECT_FALSE(s.machinePos);
  EXPECT_DOUBLE_EQ(s.pos[0], -2.5);
  EXPECT_DOUBLE_EQ(s.pos[2], 11.0);
  EXPECT_TRUE(s.hasBuffer);
  EXPECT_EQ(s.plannerFree, 15);
  EXPECT_EQ(s.rxFree, 128);
  EXPECT_TRUE(s.hasLine);
  EXPECT_EQ(s.line, 99999);
  EXPECT_DOUBLE_EQ(s.feed, 500);
  EXPECT_DOUBLE_EQ(s.spindleRpm, 8000);
  EXPECT_TRUE(s.hasWco);
  EXPECT_DOUBLE_EQ(s.wco[1], 1.551);
  EXPECT_EQ(s.pins, "XYZPDHRS");
  r = ParseReply("<Run|MPos:1.000,2.000,3.000,4.000|FS:0,0|Ov:100,100,100|A:SFM>");  // a 4th axis value
  ASSERT_EQ(r.kind, ReplyKind::kStatus);
  EXPECT_DOUBLE_EQ(r.status.pos[2], 3.0);
  EXPECT_TRUE(r.status.hasOverrides);
  EXPECT_EQ(r.status.accessories, "SFM");
  // Every state name of the document.
  for (const auto& [name, st] : std::vector<std::pair<std::string, GrblState>>{
           {"Idle", GrblState::kIdle}, {"Run", GrblState::kRun}, {"Hold:0", GrblState::kHold}, {"Jog", GrblState::kJog},
           {"Alarm", GrblState::kAlarm}, {"Door:2", GrblState::kDoor}, {"Check", GrblState::kCheck},
           {"Home", GrblState::kHome}, {"Sleep", GrblState::kSleep}}) {
    const Reply x = ParseReply("<" + name + "|MPos:0,0,0>");
    ASSERT_EQ(x.kind, ReplyKind::kStatus) << name;
    EXPECT_EQ(x.status.state, st) << name;
  }
}

TEST(GrblProtocol, MalformedStatusReportsAreNotTakenForStatus) {
  for (const char* bad : {"<Run|MPos:1,2>", "<Walk|MPos:0,0,0>", "<Idle|FS:0,0>", "<Idle|MPos:a,0,0>", "<Idle|MPos:0,0,0",
                          "<Idle|MPos:0,0,0|Bf:15>",
                          // An override no int holds (grbl_fuzz found the cast's undefined behaviour), or beyond any.
                          "<Run|MPos:0,0,0|Ov:100,100,1888888888888888888888888888888888888888888888888888888888888800>",
                          "<Run|MPos:0,0,0|Ov:-5,100,100>", "<Hold|WPos:-12.500,3.249,-10|Bf:0,-4|Ln:120>"}) {
    StatusReport s;
    EXPECT_EQ(ParseStatusReport(bad, s).code(), gbuf::ErrorCode::kProtocol) << bad;
    EXPECT_NE(ParseReply(bad).kind, ReplyKind::kStatus) << bad;
  }
}

TEST(GrblProtocol, ResponseAndPushMessages) {
  EXPECT_EQ(ParseReply("ok").kind, ReplyKind::kOk);
  Reply e = ParseReply("error:20");
  EXPECT_EQ(e.kind, ReplyKind::kError);
  EXPECT_EQ(e.code, 20);
  Reply a = ParseReply("ALARM:3");
  EXPECT_EQ(a.kind, ReplyKind::kAlarm);
  EXPECT_EQ(a.code, 3);
  Reply w = ParseReply("Grbl 1.1h ['$' for help]");
  EXPECT_EQ(w.kind, ReplyKind::kWelcome);
  EXPECT_EQ(w.text, "1.1h");
  Reply m = ParseReply("[MSG:'$H'|'$X' to unlock]");
  EXPECT_EQ(m.kind, ReplyKind::kMessage);
  EXPECT_EQ(m.text, "'$H'|'$X' to unlock");
  EXPECT_EQ(ParseReply("[GC:G0 G54 G17 G21 G90 G94 M0 T0 F0.0]").kind, ReplyKind::kFeedback);
  Reply st = ParseReply("$10=255");
  EXPECT_EQ(st.kind, ReplyKind::kSetting);
  EXPECT_EQ(st.code, 10);
  EXPECT_EQ(st.text, "255");
  // A startup line's ":ok" is not a reply to a sent line.
  EXPECT_EQ(ParseReply(">G54G20:ok").kind, ReplyKind::kStartup);
  EXPECT_EQ(ParseReply("").kind, ReplyKind::kEmpty);
  EXPECT_EQ(ParseReply("error:").kind, ReplyKind::kOther);
  EXPECT_EQ(ParseReply("oknot").kind, ReplyKind::kOther);
  // The tables: the document's texts; unknown codes say so.
  EXPECT_EQ(GrblErrorText(22), "Feed rate has not yet been set or is undefined.");
  EXPECT_NE(GrblErrorText(99).find("unknown"), std::string::npos);
  EXPECT_NE(GrblAlarmText(1).find("Hard limit"), std::string::npos);
  EXPECT_TRUE(AlarmLosesPosition(1));
  EXPECT_TRUE(AlarmLosesPosition(3));
  EXPECT_FALSE(AlarmLosesPosition(2));  // soft limit: "Machine position safely retained"
}

TEST(GrblProtocol, RealtimeBytes) {
  // commands.md: '?', '!', '~', Ctrl-X and the extended set are picked off the stream.
  for (int b : {int{'?'}, int{'!'}, int{'~'}, 0x18, 0x84, 0x85, 0x90, 0x97, 0x99, 0x9E, 0xA0, 0xA1}) EXPECT_TRUE(IsRealtimeByte(static_cast<uint8_t>(b))) << b;
  for (char b : {'G', '0', ' ', '(', ';', '$', '\n'}) EXPECT_FALSE(IsRealtimeByte(static_cast<uint8_t>(b))) << b;
  // A line that would pause or query the machine from inside its comment is refused, or
  // stripped of the comment when asked.
  auto q = PrepareLine("G1 X1 (why?)", false);
  ASSERT_FALSE(q.ok());
  EXPECT_NE(q.status().message().find("column 11"), std::string::npos) << q.status().message();
  auto u = PrepareLine("G1 X1 (\xC2\xB0)", false);  // UTF-8 degree sign: 0xC2 0xB0 are override bytes
  ASSERT_FALSE(u.ok());
  EXPECT_NE(u.status().message().find("0xC2"), std::string::npos) << u.status().message();
  auto s = PrepareLine("G1 X1 (why?) ; really!", true);
  ASSERT_TRUE(s.ok());
  EXPECT_EQ(*s, "G1 X1");
}

TEST(Targets, CommandLineTargets) {
  auto g = ParseTarget("grbl:/dev/ttyUSB0@115200", 9600);
  ASSERT_TRUE(g.ok()) << g.status().ToString();
  EXPECT_EQ(g->protocol, Protocol::kGrbl);
  EXPECT_EQ(g->transport, Transport::kSerial);
  EXPECT_EQ(g->path, "/dev/ttyUSB0");
  EXPECT_EQ(g->serial.baud, 115200);
  auto d = ParseTarget("grbl:/dev/ttyACM0", 57600);
  ASSERT_TRUE(d.ok());
  EXPECT_EQ(d->serial.baud, 57600);
  auto m = ParseTarget("modbus:/dev/ttyUSB1@19200:8E1", 9600);
  ASSERT_TRUE(m.ok());
  EXPECT_EQ(m->protocol, Protocol::kModbus);
  EXPECT_EQ(m->serial.parity, Parity::kEven);
  EXPECT_EQ(FrameFormat(m->serial), "8E1");
  auto t = ParseTarget("grbl+tcp://192.168.1.20:23", 0);
  ASSERT_TRUE(t.ok());
  EXPECT_EQ(t->transport, Transport::kTcp);
  EXPECT_EQ(t->host, "192.168.1.20");
  EXPECT_EQ(t->port, 23);
  auto v6 = ParseTarget("modbus+tcp://[::1]:502", 0);
  ASSERT_TRUE(v6.ok());
  EXPECT_EQ(v6->host, "::1");
  auto p = ParseTarget("plc+tcp://localhost:1502", 0);
  ASSERT_TRUE(p.ok());
  EXPECT_EQ(p->protocol, Protocol::kPlc);
  for (const char* bad : {"serial:/dev/ttyUSB0", "grbl:", "grbl:/dev/x@fast", "grbl:/dev/x@123456", "grbl:/dev/x@9600:9N1",
                          "grbl+tcp://host", "grbl+tcp://host:0", "grbl+tcp://host:70000", "modbus+tcp://:502"}) {
    auto b = ParseTarget(bad, 115200);
    EXPECT_EQ(b.status().code(), gbuf::ErrorCode::kInvalidArgument) << bad;
    EXPECT_NE(b.status().message().find(bad), std::string::npos) << b.status().message();
  }
}

TEST(Links, OpenErrorsNameThePortAndTheReason) {
  auto none = OpenSerial("/dev/gbcam-no-such-port", SerialOptions{});
  EXPECT_EQ(none.status().code(), gbuf::ErrorCode::kLinkOpen);
  EXPECT_NE(none.status().message().find("/dev/gbcam-no-such-port"), std::string::npos);
  auto notTty = OpenSerial("/dev/null", SerialOptions{});
  EXPECT_EQ(notTty.status().code(), gbuf::ErrorCode::kLinkOpen);
  EXPECT_NE(notTty.status().message().find("not a serial port"), std::string::npos) << notTty.status().message();
  // Nobody listens on port 1 of loopback: refused at once, not after the timeout.
  auto refused = OpenTcp("127.0.0.1", 1, 2.0);
  EXPECT_EQ(refused.status().code(), gbuf::ErrorCode::kLinkOpen);
  // 192.0.2.0/24 is TEST-NET-1 (RFC 5737): never routed, so the connect times out (or the
  // network says unreachable at once); either way within the limit, and named.
  const auto t0 = std::chrono::steady_clock::now();
  auto dark = OpenTcp("192.0.2.1", 23, 0.3);
  EXPECT_FALSE(dark.ok());
  EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), 1.5);
}
