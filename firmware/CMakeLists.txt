# Host build of the OpenCR firmware core: unit tests (GoogleTest, run by ctest), the virtual
# OpenCR on a pseudo-terminal, and (with clang) the libFuzzer target of the packet parser.
#   cmake -S firmware -B firmware/build -DCMAKE_BUILD_TYPE=Release
#   cmake --build firmware/build -j2 && ctest --test-dir firmware/build --output-on-failure
cmake_minimum_required(VERSION 3.16)
project(opencr_mecanum_firmware LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

# The portable core lives in the sketch's src/ folder so that the Arduino IDE compiles it too.
set(CORE_DIR ${CMAKE_CURRENT_SOURCE_DIR}/opencr_mecanum/src)
set(CORE_SOURCES
  ${CORE_DIR}/mecanum_core/protocol.cpp
  ${CORE_DIR}/mecanum_core/control_table.cpp
  ${CORE_DIR}/mecanum_core/wheels.cpp
  ${CORE_DIR}/mecanum_core/board.cpp
)
set(WARNINGS -Wall -Wextra -Wpedantic -Wshadow -Wconversion -Wno-sign-conversion)

# The core is built as the board builds it: C++11 with GNU extensions (platform.txt: -std=gnu++11).
add_library(mecanum_core STATIC ${CORE_SOURCES})
set_target_properties(mecanum_core PROPERTIES CXX_STANDARD 11 CXX_EXTENSIONS ON)
target_include_directories(mecanum_core PUBLIC ${CORE_DIR})
target_compile_options(mecanum_core PRIVATE ${WARNINGS})

add_library(sim_xl430 STATIC host/sim_xl430.cpp)
target_include_directories(sim_xl430 PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/host)
target_link_libraries(sim_xl430 PUBLIC mecanum_core)
target_compile_options(sim_xl430 PRIVATE -Wall -Wextra)

add_executable(virtual_opencr host/virtual_opencr.cpp)
target_link_libraries(virtual_opencr PRIVATE sim_xl430)
target_compile_options(virtual_opencr PRIVATE -Wall -Wextra)

enable_testing()
find_package(GTest REQUIRED)
add_executable(firmware_tests
  test/test_protocol.cpp
  test/test_control_table.cpp
  test/test_board.cpp
  test/test_wheels.cpp
)
target_link_libraries(firmware_tests PRIVATE sim_xl430 GTest::gtest GTest::gtest_main)
target_compile_options(firmware_tests PRIVATE -Wall -Wextra)
include(GoogleTest)
gtest_discover_tests(firmware_tests)

# libFuzzer needs clang; with another compiler the pytest test (test/firmware) builds it with
# clang++ directly.
if(CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  add_executable(fuzz_parser fuzz/fuzz_parser.cpp host/sim_xl430.cpp ${CORE_SOURCES})
  target_include_directories(fuzz_parser PRIVATE ${CORE_DIR} ${CMAKE_CURRENT_SOURCE_DIR}/host)
  target_compile_options(fuzz_parser PRIVATE -g -O1 -fsanitize=fuzzer,address,undefined)
  target_link_options(fuzz_parser PRIVATE -fsanitize=fuzzer,address,undefined)
endif()
