// qrlandmark: common vocabulary of every stage: errors, atomic file output, units.
#pragma once

#include <cstddef>
#include <filesystem>
#include <functional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace qrl {

// Thrown for misuse of the API and for runtime failures the caller cannot act on (an unreadable
// file, a failed write). Expected failures (nothing detected, a malformed payload) are values.
class Error : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// For a process that detects frame after frame: sets the C allocator (glibc's) to keep the memory
// a frame frees for the next, instead of returning it to the system and taking it back as fresh
// pages (140-270 page faults a 640 x 480 landmark frame; up to 4.6 ms where faults are slow, as at
// times on a virtualised machine; docs/detect.md, "Time: the heap from frame to frame").
// Process-wide, so it is the application's call: the library never makes it; `qrlandmark` and the
// benchmarks do at start. The process then keeps up to 64 MB of freed memory. Returns false (and
// changes nothing) under another allocator or a sanitiser's.
bool keep_heap_for_frames();

// Thrown by command-line parsing helpers for a bad option value (exit code 2 in the CLI).
class UsageError : public Error {
 public:
  using Error::Error;
};

// Writes `bytes` to `path` atomically: to a temporary file in the same folder, flushed, then
// renamed over `path`. A crash or error never leaves a half-written `path`. Throws qrl::Error.
void write_file_atomic(const std::filesystem::path& path, std::string_view bytes);

// Like write_file_atomic, for writers that need a file name (cairo, OpenCV): `write(tmp)` must
// create the file `tmp`; on success it is renamed to `path`, on any failure it is removed.
void write_file_atomic_with(const std::filesystem::path& path,
                            const std::function<void(const std::filesystem::path& tmp)>& write);

// Several files as one update (a map's YAML + PGM + PNG): every file is first written to a temporary
// sibling, then all are renamed in order. A crash or error while writing leaves every old file as it
// was (only a crash between two renames, microseconds apart, can leave a mix). Throws qrl::Error.
void write_files_atomic(const std::vector<std::pair<std::filesystem::path, std::string>>& files);

// Reads a whole file. Throws qrl::Error naming the file when it cannot be read.
std::string read_file(const std::filesystem::path& path);

constexpr double kPi = 3.14159265358979323846;
constexpr double deg2rad(double deg) { return deg * kPi / 180.0; }
constexpr double rad2deg(double rad) { return rad * 180.0 / kPi; }

}  // namespace qrl
