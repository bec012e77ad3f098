// Stand-in for ROBOTIS's Dynamixel2Arduino (the parts the sketch uses), after the library's
// public headers (Master class, sync read/write descriptors).
#pragma once
#include <stdint.h>

namespace DYNAMIXEL {
typedef struct InfoSyncBulkBuffer {
  uint8_t* p_buf;
  uint16_t buf_capacity;
  uint16_t gen_length;
  bool is_completed;
} InfoSyncBulkBuffer_t;
typedef struct XELInfoSyncRead {
  uint8_t* p_recv_buf;
  uint8_t id;
  uint8_t error;
} XELInfoSyncRead_t;
typedef struct InfoSyncReadInst {
  uint16_t addr;
  uint16_t addr_length;
  XELInfoSyncRead_t* p_xels;
  uint8_t xel_count;
  bool is_info_changed;
  InfoSyncBulkBuffer_t packet;
} InfoSyncReadInst_t;
typedef struct XELInfoSyncWrite {
  uint8_t* p_data;
  uint8_t id;
} XELInfoSyncWrite_t;
typedef struct InfoSyncWriteInst {
  uint16_t addr;
  uint16_t addr_length;
  XELInfoSyncWrite_t* p_xels;
  uint8_t xel_count;
  bool is_info_changed;
  InfoSyncBulkBuffer_t packet;
} InfoSyncWriteInst_t;
}  // namespace DYNAMIXEL

class Dynamixel2Arduino {
 public:
  template <typename Port>
  Dynamixel2Arduino(Port&, int) {}
  void begin(unsigned long) {}
  bool setPortProtocolVersion(float) { return true; }
  bool write(uint8_t, uint16_t, const uint8_t*, uint16_t, uint32_t = 10) { return true; }
  int32_t read(uint8_t, uint16_t, uint16_t, uint8_t*, uint16_t, uint32_t = 10) { return 0; }
  bool syncWrite(DYNAMIXEL::InfoSyncWriteInst_t*, uint32_t = 10) { return true; }
  uint8_t syncRead(DYNAMIXEL::InfoSyncReadInst_t*, uint32_t = 10) { return 0; }
  bool reboot(uint8_t, uint32_t = 100) { return true; }
};
