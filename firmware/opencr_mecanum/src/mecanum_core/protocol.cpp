#include "protocol.hpp"

#include <string.h>

namespace mecanum_fw {
namespace dxl {
namespace {

constexpr uint8_t kHeader[4] = {0xFF, 0xFF, 0xFD, 0x00};

// One CRC step per bit, polynomial 0x8005 (the e-manual's table holds these for each byte). The
// table is not built at compile time: a constexpr constructor with a loop is C++14, and the board
// builds C++11. Eight shifts per byte cost nothing at the link's rates.
inline uint16_t crc_byte(uint16_t crc, uint8_t byte) {
  crc = static_cast<uint16_t>(crc ^ (static_cast<uint16_t>(byte) << 8));
  for (int bit = 0; bit < 8; ++bit) {
    crc = (crc & 0x8000) ? static_cast<uint16_t>((crc << 1) ^ 0x8005)
                         : static_cast<uint16_t>(crc << 1);
  }
  return crc;
}

// Appends payload bytes with stuffing: after every FF FF FD (counted on the un-stuffed payload,
// as ROBOTIS's SDK does) an extra FD goes out.
class StuffingWriter {
 public:
  StuffingWriter(uint8_t* out, size_t capacity, size_t start)
      : out_(out), capacity_(capacity), pos_(start) {}
  void put(uint8_t b) {
    emit(b);
    if (b == 0xFD && prev1_ == 0xFF && prev2_ == 0xFF) emit(0xFD);
    prev2_ = prev1_;
    prev1_ = b;
  }
  bool overflow() const { return overflow_; }
  size_t pos() const { return pos_; }

 private:
  void emit(uint8_t b) {
    if (pos_ < capacity_) {
      out_[pos_] = b;
    } else {
      overflow_ = true;
    }
    ++pos_;
  }
  uint8_t* out_;
  size_t capacity_;
  size_t pos_;
  // Start as if preceded by non-FF bytes: LEN_H is never 0xFF for LEN <= kMaxLength.
  uint8_t prev1_ = 0;
  uint8_t prev2_ = 0;
  bool overflow_ = false;
};

}  // namespace

uint16_t crc16(uint16_t crc_accum, const uint8_t* data, size_t size) {
  for (size_t j = 0; j < size; ++j) crc_accum = crc_byte(crc_accum, data[j]);
  return crc_accum;
}

size_t build_packet(uint8_t id, uint8_t instruction, const uint8_t* params_a, size_t size_a,
                    const uint8_t* params_b, size_t size_b, uint8_t* out, size_t capacity) {
  if (capacity < kHeaderSize + 3) return 0;
  memcpy(out, kHeader, sizeof(kHeader));
  out[4] = id;
  StuffingWriter w(out, capacity, kHeaderSize);
  w.put(instruction);
  for (size_t i = 0; i < size_a; ++i) w.put(params_a[i]);
  for (size_t i = 0; i < size_b; ++i) w.put(params_b[i]);
  const size_t crc_at = w.pos();
  const size_t total = crc_at + 2;
  const size_t length = total - kHeaderSize;
  if (w.overflow() || total > capacity || length > 0xFFFF) return 0;
  put_u16(out + 5, static_cast<uint16_t>(length));
  put_u16(out + crc_at, crc16(0, out, crc_at));
  return total;
}

size_t build_status(uint8_t id, Error error, const uint8_t* data, size_t size, uint8_t* out,
                    size_t capacity) {
  const uint8_t err = static_cast<uint8_t>(error);
  return build_packet(id, static_cast<uint8_t>(Instruction::kStatus), &err, 1, data, size, out,
                      capacity);
}

void Parser::expire(uint32_t now_ms) {
  if (size_ == 0 || now_ms - last_byte_ms_ < kFrameTimeoutMs) return;
  // Everything buffered is older than a frame time-out: a frame whose bytes stopped (a lone
  // partial header is just noise). Any packet inside would be stale: drop it all.
  if (size_ >= sizeof(kHeader)) ++bad_frames_;
  size_ = 0;
}

void Parser::push(uint8_t byte, uint32_t now_ms) {
  expire(now_ms);
  if (size_ == sizeof(buf_)) drop_front(1);
  buf_[size_++] = byte;
  last_byte_ms_ = now_ms;
}

void Parser::drop_front(size_t count) {
  if (count >= size_) {
    size_ = 0;
    return;
  }
  memmove(buf_, buf_ + count, size_ - count);
  size_ -= count;
}

size_t Parser::find_header(size_t from) const {
  for (size_t start = from; start < size_; ++start) {
    size_t n = 0;
    while (n < sizeof(kHeader) && start + n < size_ && buf_[start + n] == kHeader[n]) ++n;
    if (n == sizeof(kHeader) || start + n == size_) return start;
  }
  return size_;
}

Parser::Result Parser::poll(uint32_t now_ms, Packet* out) {
  expire(now_ms);
  for (;;) {
    drop_front(find_header(0));
    if (size_ == 0) return Result::kNone;
    const bool complete_header = size_ >= kHeaderSize;
    const uint16_t length = complete_header ? get_u16(buf_ + 5) : 0;
    if (complete_header && (length < 3 || length > kMaxLength)) {
      ++bad_frames_;
      drop_front(1);
      continue;
    }
    if (!complete_header || size_ < kHeaderSize + length) return Result::kNone;
    const size_t crc_at = kHeaderSize + length - 2;
    if (crc16(0, buf_, crc_at) != get_u16(buf_ + crc_at)) {
      ++bad_frames_;
      out->id = buf_[4];
      drop_front(1);
      return Result::kCrcError;
    }
    // Un-stuff INST..last param: drop the first FD of every FF FF FD FD.
    out->id = buf_[4];
    size_t n = 0;
    bool have_instruction = false;
    for (size_t i = kHeaderSize; i < crc_at; ++i) {
      const bool stuffed = buf_[i] == 0xFD && i + 1 < crc_at && buf_[i + 1] == 0xFD &&
                           buf_[i - 1] == 0xFF && buf_[i - 2] == 0xFF && i >= kHeaderSize + 2;
      if (stuffed) continue;
      if (!have_instruction) {
        out->instruction = buf_[i];
        have_instruction = true;
      } else {
        out->params[n++] = buf_[i];
      }
    }
    out->param_count = static_cast<uint16_t>(n);
    // Fresh: completed by the newest byte (expire() has removed anything older).
    const bool fresh = kHeaderSize + length == size_;
    drop_front(kHeaderSize + length);
    return fresh ? Result::kPacket : Result::kStale;
  }
}

}  // namespace dxl
}  // namespace mecanum_fw
