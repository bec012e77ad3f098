// Protocol 2.0 framing: the ROBOTIS e-manual's golden packets, byte stuffing, and the streaming
// parser's resynchronisation.
#include <gtest/gtest.h>

#include "mecanum_core/protocol.hpp"
#include "test_support.hpp"

namespace mecanum_fw {
namespace {

using testing::Bytes;
using testing::packet;

// From the e-manual (Protocol 2.0, "Instruction Details" examples).
const Bytes kPingId1 = {0xFF, 0xFF, 0xFD, 0x00, 0x01, 0x03, 0x00, 0x01, 0x19, 0x4E};
const Bytes kPingStatusId1 = {0xFF, 0xFF, 0xFD, 0x00, 0x01, 0x07, 0x00,
                              0x55, 0x00, 0x06, 0x04, 0x26, 0x65, 0x5D};
const Bytes kReadId1 = {0xFF, 0xFF, 0xFD, 0x00, 0x01, 0x07, 0x00, 0x02, 0x84, 0x00, 0x04, 0x00, 0x1D, 0x15};
const Bytes kWriteId1 = {0xFF, 0xFF, 0xFD, 0x00, 0x01, 0x09, 0x00, 0x03,
                         0x74, 0x00, 0x00, 0x02, 0x00, 0x00, 0xCA, 0x89};

uint16_t trailing_crc(const Bytes& p) { return dxl::get_u16(p.data() + p.size() - 2); }

TEST(Crc16, MatchesTheEManualPackets) {
  for (const Bytes& p : {kPingId1, kPingStatusId1, kReadId1, kWriteId1}) {
    EXPECT_EQ(dxl::crc16(0, p.data(), p.size() - 2), trailing_crc(p));
  }
}

TEST(BuildPacket, ReproducesTheEManualInstructions) {
  EXPECT_EQ(packet(1, 0x01), kPingId1);
  EXPECT_EQ(packet(1, 0x02, {0x84, 0x00, 0x04, 0x00}), kReadId1);
  EXPECT_EQ(packet(1, 0x03, {0x74, 0x00, 0x00, 0x02, 0x00, 0x00}), kWriteId1);
}

TEST(BuildStatus, ReproducesTheEManualPingStatus) {
  uint8_t out[32];
  const uint8_t data[3] = {0x06, 0x04, 0x26};  // model 1030 (XM430-W350), firmware 0x26
  const size_t n = dxl::build_status(1, dxl::Error::kNone, data, 3, out, sizeof(out));
  EXPECT_EQ(Bytes(out, out + n), kPingStatusId1);
}

TEST(BuildPacket, StuffsAHeaderPatternInTheParameters) {
  const Bytes p = packet(1, 0x03, {0x10, 0x00, 0xFF, 0xFF, 0xFD, 0x01});
  const Bytes expected_body = {0x03, 0x10, 0x00, 0xFF, 0xFF, 0xFD, 0xFD, 0x01};
  ASSERT_EQ(p.size(), 7 + expected_body.size() + 2);
  EXPECT_EQ(Bytes(p.begin() + 7, p.end() - 2), expected_body);
  EXPECT_EQ(dxl::get_u16(p.data() + 5), expected_body.size() + 2);  // LEN counts the stuffing
  EXPECT_EQ(dxl::crc16(0, p.data(), p.size() - 2), trailing_crc(p));
}

TEST(BuildPacket, RefusesWhatDoesNotFit) {
  uint8_t out[12];
  const uint8_t params[8] = {};
  EXPECT_EQ(dxl::build_packet(1, 0x03, params, 8, nullptr, 0, out, sizeof(out)), 0u);
}

struct Fed {
  std::vector<dxl::Packet> packets;
  int crc_errors = 0;
  int stale = 0;
};

Fed feed(dxl::Parser& parser, const Bytes& bytes, uint32_t now_ms = 0) {
  Fed fed;
  static dxl::Packet p;
  for (uint8_t b : bytes) {
    parser.push(b, now_ms);
    for (;;) {
      const auto r = parser.poll(now_ms, &p);
      if (r == dxl::Parser::Result::kNone) break;
      if (r == dxl::Parser::Result::kPacket) fed.packets.push_back(p);
      if (r == dxl::Parser::Result::kCrcError) ++fed.crc_errors;
      if (r == dxl::Parser::Result::kStale) ++fed.stale;
    }
  }
  return fed;
}

TEST(Parser, ParsesTheEManualRead) {
  dxl::Parser parser;
  Fed fed = feed(parser, kReadId1);
  ASSERT_EQ(fed.packets.size(), 1u);
  EXPECT_EQ(fed.packets[0].id, 1);
  EXPECT_EQ(fed.packets[0].instruction, 0x02);
  ASSERT_EQ(fed.packets[0].param_count, 4);
  EXPECT_EQ(dxl::get_u16(fed.packets[0].params), 132);
  EXPECT_EQ(dxl::get_u16(fed.packets[0].params + 2), 4);
  EXPECT_EQ(parser.bad_frame_count(), 0u);
}

TEST(Parser, UnstuffsParameters) {
  const Bytes params = {0x10, 0x00, 0xFF, 0xFF, 0xFD, 0xFD, 0xFF, 0xFF, 0xFD, 0x01};
  dxl::Parser parser;
  Fed fed = feed(parser, packet(7, 0x03, params));
  ASSERT_EQ(fed.packets.size(), 1u);
  EXPECT_EQ(Bytes(fed.packets[0].params, fed.packets[0].params + fed.packets[0].param_count), params);
}

TEST(Parser, SkipsGarbageBetweenPackets) {
  dxl::Parser parser;
  Bytes stream = {0x00, 0xFF, 0x13, 0xFF, 0xFF, 0x37, 0xFF, 0xFF, 0xFD, 0x01};
  stream.insert(stream.end(), kPingId1.begin(), kPingId1.end());
  stream.insert(stream.end(), {0xFD, 0x00, 0xAA});
  stream.insert(stream.end(), kReadId1.begin(), kReadId1.end());
  Fed fed = feed(parser, stream);
  ASSERT_EQ(fed.packets.size(), 2u);
  EXPECT_EQ(fed.packets[0].instruction, 0x01);
  EXPECT_EQ(fed.packets[1].instruction, 0x02);
  EXPECT_EQ(parser.bad_frame_count(), 0u);  // noise outside frames is not a frame
}

TEST(Parser, FindsAPacketThatATruncatedFrameSwallowed) {
  dxl::Parser parser;
  Bytes stream(kReadId1.begin(), kReadId1.begin() + 9);  // header, LEN 7, cut after 2 bytes
  stream.insert(stream.end(), kPingId1.begin(), kPingId1.end());
  Fed fed = feed(parser, stream);
  ASSERT_EQ(fed.packets.size(), 1u);
  EXPECT_EQ(fed.packets[0].instruction, 0x01);
  EXPECT_EQ(parser.bad_frame_count(), 1u);
}

TEST(Parser, MarksPacketsHiddenInAFailedFrameAsStale) {
  dxl::Parser parser;
  // A corrupted LEN (25) makes the parser wait for 32 bytes: two whole pings and part of a
  // third go into that frame before its CRC fails.
  Bytes stream = {0xFF, 0xFF, 0xFD, 0x00, 0x01, 25, 0x00};
  for (int i = 0; i < 3; ++i) stream.insert(stream.end(), kPingId1.begin(), kPingId1.end());
  Fed fed = feed(parser, stream);
  EXPECT_EQ(fed.stale, 2);  // their master timed out long ago: not answered
  ASSERT_EQ(fed.packets.size(), 1u);  // the third completes with the newest byte: answered
  EXPECT_EQ(parser.bad_frame_count(), 1u);
}

TEST(Parser, CountsABadCrcAndReportsItsId) {
  dxl::Parser parser;
  Bytes bad = kReadId1;
  bad[9] ^= 0x40;
  static dxl::Packet p;
  for (uint8_t b : bad) parser.push(b, 0);
  EXPECT_EQ(parser.poll(0, &p), dxl::Parser::Result::kCrcError);
  EXPECT_EQ(p.id, 1);
  EXPECT_EQ(parser.poll(0, &p), dxl::Parser::Result::kNone);
  EXPECT_EQ(parser.bad_frame_count(), 1u);
  Fed fed = feed(parser, kPingId1);
  EXPECT_EQ(fed.packets.size(), 1u);
}

TEST(Parser, RejectsImpossibleLengths) {
  dxl::Parser parser;
  Fed fed = feed(parser, {0xFF, 0xFF, 0xFD, 0x00, 0x01, 0x02, 0x00});  // LEN 2 < 3
  fed = feed(parser, {0xFF, 0xFF, 0xFD, 0x00, 0x01, 0xFF, 0x7F});      // LEN 32767 > max
  EXPECT_EQ(parser.bad_frame_count(), 2u);
  EXPECT_EQ(parser.buffered(), 0u);
  fed = feed(parser, kPingId1);
  EXPECT_EQ(fed.packets.size(), 1u);
}

TEST(Parser, GivesUpAFrameWhoseBytesStopped) {
  dxl::Parser parser;
  feed(parser, Bytes(kReadId1.begin(), kReadId1.begin() + 10), 100);
  static dxl::Packet p;
  EXPECT_EQ(parser.poll(100 + dxl::Parser::kFrameTimeoutMs - 1, &p), dxl::Parser::Result::kNone);
  EXPECT_EQ(parser.bad_frame_count(), 0u);
  EXPECT_EQ(parser.poll(100 + dxl::Parser::kFrameTimeoutMs, &p), dxl::Parser::Result::kNone);
  EXPECT_EQ(parser.bad_frame_count(), 1u);
  EXPECT_EQ(parser.buffered(), 0u);
  Fed fed = feed(parser, kPingId1, 200);
  EXPECT_EQ(fed.packets.size(), 1u);
}

TEST(Parser, AFrameWhoseBytesStoppedIsDroppedWholeWhenTheNextByteComes) {
  dxl::Parser parser;
  Bytes stream(kReadId1.begin(), kReadId1.begin() + 7);  // a header ...
  stream[5] = 12;  // ... whose LEN (12) swallows the whole ping that follows, and waits for more
  stream.insert(stream.end(), kPingId1.begin(), kPingId1.end());
  EXPECT_TRUE(feed(parser, stream, 100).packets.empty());
  // The next request comes after a pause: the old frame (and the stale ping in it) is gone.
  Fed fed = feed(parser, kReadId1, 100 + dxl::Parser::kFrameTimeoutMs);
  ASSERT_EQ(fed.packets.size(), 1u);
  EXPECT_EQ(fed.packets[0].instruction, 0x02);
  EXPECT_EQ(fed.stale, 0);
  EXPECT_EQ(parser.bad_frame_count(), 1u);
}

TEST(Parser, ParsesBackToBackPacketsInOneBurst) {
  dxl::Parser parser;
  Bytes stream;
  for (int i = 0; i < 5; ++i) stream.insert(stream.end(), kWriteId1.begin(), kWriteId1.end());
  EXPECT_EQ(feed(parser, stream).packets.size(), 5u);
}

}  // namespace
}  // namespace mecanum_fw
