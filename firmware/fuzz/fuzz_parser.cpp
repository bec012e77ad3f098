// libFuzzer target: the Protocol 2.0 parser and the whole device answer path on arbitrary bytes.
//
// Three passes over each input: the raw bytes into the parser, the raw bytes into a board, and
// valid packets built from the bytes into a board (so the CRC does not hide the handlers).
// Oracles besides the sanitizers (ASan, UBSan):
//  * every packet the parser accepts re-encodes and re-parses to the same packet;
//  * everything the board sends back is a well-formed status packet of ID 200 with a good CRC.
//
//   clang++ -std=c++17 -g -O1 -fsanitize=fuzzer,address,undefined -I../opencr_mecanum/src -I../host \
//       fuzz_parser.cpp ../opencr_mecanum/src/mecanum_core/*.cpp ../host/sim_xl430.cpp -o fuzz_parser
//   ./fuzz_parser -max_total_time=30 corpus/
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "mecanum_core/board.hpp"
#include "mecanum_core/protocol.hpp"
#include "sim_xl430.hpp"

namespace {

using namespace mecanum_fw;

void check(bool ok) {
  if (!ok) abort();
}

// Checks the board's output as it comes: a stream of complete, valid status packets only.
class CheckingSink : public ByteSink {
 public:
  void write(const uint8_t* data, size_t size) override {
    for (size_t i = 0; i < size; ++i) {
      parser_.push(data[i], 0);
      for (;;) {
        const dxl::Parser::Result r = parser_.poll(0, &packet_);
        if (r == dxl::Parser::Result::kNone) break;
        check(r == dxl::Parser::Result::kPacket);
        check(packet_.id == table::kDeviceId);
        check(packet_.instruction == static_cast<uint8_t>(dxl::Instruction::kStatus));
        check(packet_.param_count >= 1);
        check((packet_.params[0] & 0x7F) <= static_cast<uint8_t>(dxl::Error::kAccess));
      }
    }
    check(parser_.bad_frame_count() == 0);
    check(parser_.buffered() == 0);  // every write is whole packets
  }

 private:
  dxl::Parser parser_;
  dxl::Packet packet_;
};

dxl::Packet g_packet;
dxl::Packet g_again;
uint8_t g_frame[dxl::kMaxFrame + 16];

void round_trip(const dxl::Packet& p) {
  check(p.param_count <= dxl::kMaxParams);
  const size_t n = dxl::build_packet(p.id, p.instruction, p.params, p.param_count, nullptr, 0,
                                     g_frame, sizeof(g_frame));
  if (n == 0) return;  // stuffing made it longer than a frame may be: fine, it was received
  dxl::Parser parser;
  int got = 0;
  for (size_t i = 0; i < n; ++i) {
    parser.push(g_frame[i], 0);
    while (parser.poll(0, &g_again) == dxl::Parser::Result::kPacket) {
      ++got;
      check(g_again.id == p.id && g_again.instruction == p.instruction &&
            g_again.param_count == p.param_count &&
            memcmp(g_again.params, p.params, p.param_count) == 0);
    }
  }
  check(got == 1 && parser.bad_frame_count() == 0);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  // 1. The parser alone; the clock advances by 7 ms per byte so frame time-outs happen too.
  dxl::Parser parser;
  uint32_t t = 0;
  for (size_t i = 0; i < size; ++i) {
    parser.push(data[i], t);
    t += 7;
    for (;;) {
      const dxl::Parser::Result r = parser.poll(t, &g_packet);
      if (r == dxl::Parser::Result::kNone) break;
      if (r == dxl::Parser::Result::kPacket || r == dxl::Parser::Result::kStale) {
        round_trip(g_packet);
      }
    }
  }
  // 2. The board: the bytes in chunks, with update() (safety, servo cycle) in between.
  // A fresh board per input keeps runs reproducible.
  sim::SimXl430Bus bus_storage;
  CheckingSink sink;
  Board board_storage(bus_storage, sink);
  sim::SimXl430Bus* bus = &bus_storage;
  Board* board = &board_storage;
  uint32_t now = 1;
  bus->advance_to(now);
  board->begin(now);
  Sensors sensors;
  sensors.battery_mv = 11100;
  size_t i = 0;
  while (i < size) {
    const size_t chunk = 1 + data[i] % 32;
    const size_t n = chunk < size - i ? chunk : size - i;
    board->receive(data + i, n, now);
    i += n;
    now += 3;
    bus->advance_to(now);
    board->update(now, sensors);
  }
  // 3. Valid packets built from the input, so the CRC does not hide the handlers and the
  //    un-stuffing from the fuzzer: each chunk is (id selector, instruction, length, params).
  sim::SimXl430Bus bus2;
  CheckingSink sink2;
  Board board2(bus2, sink2);
  now = 1;
  bus2.advance_to(now);
  board2.begin(now);
  static const uint8_t kIds[4] = {table::kDeviceId, dxl::kBroadcastId, 1, table::kDeviceId};
  static const uint8_t kInstructions[8] = {0x01, 0x02, 0x03, 0x82, 0x83, 0x92, 0x93, 0x08};
  i = 0;
  while (i + 3 <= size) {
    g_packet.id = kIds[data[i] & 3];
    g_packet.instruction = (data[i] & 4) ? data[i + 1] : kInstructions[data[i + 1] & 7];
    size_t n = data[i + 2];
    i += 3;
    if (n > size - i) n = size - i;
    memcpy(g_packet.params, data + i, n);
    g_packet.param_count = static_cast<uint16_t>(n);
    i += n;
    round_trip(g_packet);  // arbitrary parameters, stuffing included, survive the wire
    const size_t len = dxl::build_packet(g_packet.id, g_packet.instruction, g_packet.params, n,
                                         nullptr, 0, g_frame, sizeof(g_frame));
    board2.receive(g_frame, len, now);
    now += 4;
    bus2.advance_to(now);
    board2.update(now, sensors);
  }
  return 0;
}
