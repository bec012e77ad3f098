// Dynamixel Protocol 2.0 framing: CRC-16, byte stuffing, packet building and a streaming parser.
//
// Packet layout (e-manual, "Protocol 2.0"): FF FF FD 00 | ID | LEN_L LEN_H | INST | PARAMS | CRC_L CRC_H.
// LEN counts the bytes after the LEN field (instruction + stuffed parameters + CRC). Byte stuffing
// keeps a header out of the payload: every FF FF FD from INST onwards is sent as FF FF FD FD. The
// CRC covers the stuffed packet from the header up to the last parameter byte.
//
// Portable C++11 (what the board builds: gnu++11): no Arduino headers, no heap, no exceptions.
#pragma once

#include <stddef.h>
#include <stdint.h>

namespace mecanum_fw {
namespace dxl {

constexpr uint8_t kBroadcastId = 0xFE;
constexpr size_t kHeaderSize = 7;  // FF FF FD 00 ID LEN_L LEN_H
// Largest LEN this parser accepts (instruction + stuffed params + CRC). Big enough for a WRITE of
// the whole control table even if every byte needed stuffing.
constexpr uint16_t kMaxLength = 512;
constexpr size_t kMaxFrame = kHeaderSize + kMaxLength;
constexpr size_t kMaxParams = kMaxLength - 3;

enum class Instruction : uint8_t {
  kPing = 0x01,
  kRead = 0x02,
  kWrite = 0x03,
  kReboot = 0x08,
  kStatus = 0x55,
  kSyncRead = 0x82,
  kSyncWrite = 0x83,
  kBulkRead = 0x92,
  kBulkWrite = 0x93,
};

// Status packet error codes (the error byte's low 7 bits).
enum class Error : uint8_t {
  kNone = 0x00,
  kResultFail = 0x01,
  kInstruction = 0x02,
  kCrc = 0x03,
  kDataRange = 0x04,
  kDataLength = 0x05,
  kDataLimit = 0x06,
  kAccess = 0x07,
};

// CRC-16 (polynomial 0x8005, no reflection, initial value crc_accum), as in the e-manual.
uint16_t crc16(uint16_t crc_accum, const uint8_t* data, size_t size);

// Builds a packet into out[0..capacity): header, id, length, instruction, the concatenation of
// params_a and params_b (stuffed), CRC. Two parameter spans let a status packet put its error
// byte before the data without a copy. Returns the packet size, or 0 if it does not fit.
size_t build_packet(uint8_t id, uint8_t instruction, const uint8_t* params_a, size_t size_a,
                    const uint8_t* params_b, size_t size_b, uint8_t* out, size_t capacity);

// Builds a status packet (instruction 0x55) with an error byte and data.
size_t build_status(uint8_t id, Error error, const uint8_t* data, size_t size, uint8_t* out,
                    size_t capacity);

// One received packet, parameters already un-stuffed.
struct Packet {
  uint8_t id;
  uint8_t instruction;
  uint16_t param_count;
  uint8_t params[kMaxParams];
};

// Streaming parser. Feed bytes with push(), then call poll() until it returns kNone.
//
// Resynchronisation: a frame that fails (impossible length or bad CRC) is counted in
// bad_frame_count(), and the search for the next header restarts one byte after the failed
// header, so a good packet that a truncated one swallowed is still found. A partial frame whose
// bytes stopped for kFrameTimeoutMs is counted and dropped whole. Bytes outside any frame are
// skipped silently.
// Polled after every byte (as the board does), a packet is kPacket exactly when its last byte is
// the newest one; one found later, inside the remains of a failed frame, is kStale: answering it
// late would hand its master's next request the wrong status packet.
class Parser {
 public:
  enum class Result : uint8_t {
    kNone,      // nothing complete yet
    kPacket,    // *out holds a packet with a good CRC
    kCrcError,  // a frame with a bad CRC; out->id holds its (unverified) ID, nothing else
    kStale,     // a good packet that a failed frame had hidden: it ended before the newest
                // byte, so its master has given up on it; *out holds it, answering is wrong
  };

  // Time without a byte after which a partial frame is given up, ms.
  static constexpr uint32_t kFrameTimeoutMs = 50;

  // Appends one byte received at now_ms (after expire(now_ms)). If the buffer is full (cannot
  // happen with a bounded LEN, kept as a guard) the oldest byte is dropped.
  void push(uint8_t byte, uint32_t now_ms);
  // Extracts the next complete packet, if any (after expire(now_ms)).
  Result poll(uint32_t now_ms, Packet* out);
  // Gives up a partial frame whose last byte is kFrameTimeoutMs old or older (counted as bad).
  void expire(uint32_t now_ms);

  uint32_t bad_frame_count() const { return bad_frames_; }
  size_t buffered() const { return size_; }

 private:
  void drop_front(size_t count);
  // Index of the first position that may start a header (a full or partial match at the end).
  size_t find_header(size_t from) const;

  uint8_t buf_[kMaxFrame] = {};
  size_t size_ = 0;
  uint32_t last_byte_ms_ = 0;
  uint32_t bad_frames_ = 0;
};

// Little-endian helpers (the control table and the protocol are little-endian).
inline uint16_t get_u16(const uint8_t* p) {
  return static_cast<uint16_t>(p[0] | (static_cast<uint16_t>(p[1]) << 8));
}
inline uint32_t get_u32(const uint8_t* p) {
  return static_cast<uint32_t>(p[0]) | (static_cast<uint32_t>(p[1]) << 8) |
         (static_cast<uint32_t>(p[2]) << 16) | (static_cast<uint32_t>(p[3]) << 24);
}
inline void put_u16(uint8_t* p, uint16_t v) {
  p[0] = static_cast<uint8_t>(v);
  p[1] = static_cast<uint8_t>(v >> 8);
}
inline void put_u32(uint8_t* p, uint32_t v) {
  p[0] = static_cast<uint8_t>(v);
  p[1] = static_cast<uint8_t>(v >> 8);
  p[2] = static_cast<uint8_t>(v >> 16);
  p[3] = static_cast<uint8_t>(v >> 24);
}

}  // namespace dxl
}  // namespace mecanum_fw
