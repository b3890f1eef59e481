// SPDX-License-Identifier: MIT
/// @file
/// @brief Whole-file I/O: write_file_atomically (temporary file, flush, fsync, rename, so the last
/// good file survives any failure) and read_file. The one operating-system call they need, forcing a
/// file's data to the storage device, is io::sync_file; the rest is the standard library.
#pragma once
#include <simbelief/core/error.hpp>

#include <concepts>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <ostream>
#include <string>
#include <system_error>

#if defined(__unix__) || defined(__APPLE__)
#include <fcntl.h>
#include <unistd.h>
#define SIMBELIEF_DETAIL_POSIX_FILES 1
#endif

namespace simbelief {
namespace io {

/// Forces the data of the file at `path` to the storage device (POSIX fsync), so that a rename
/// that follows cannot expose an empty or partial file after a power loss. Best effort: returns
/// false when the file cannot be opened or synced; always false on systems without POSIX files,
/// where the data reaches the device when the operating system writes it back.
inline bool sync_file(const std::filesystem::path& path) noexcept {
#if defined(SIMBELIEF_DETAIL_POSIX_FILES)
  const int fd = ::open(path.c_str(), O_RDONLY);
  if (fd < 0) return false;
  const bool synced = ::fsync(fd) == 0;
  ::close(fd);
  return synced;
#else
  (void)path;
  return false;
#endif
}

}  // namespace io

/// Writes a file atomically: `write(os)` fills a temporary file in the same folder, which is
/// flushed and fsync'ed, then renamed over `path`. On any failure `path` is left as it was.
/// @throws SerializationError naming the file on failure.
template <class Writer>
  requires std::invocable<Writer&, std::ostream&>
void write_file_atomically(const std::filesystem::path& path, Writer&& write) {
  const std::filesystem::path tmp = path.string() + ".tmp";
  {
    std::ofstream os(tmp, std::ios::binary | std::ios::trunc);
    if (!os) throw SerializationError("cannot open " + tmp.string() + " for writing");
    try {
      write(static_cast<std::ostream&>(os));
    } catch (...) {  // no half-written temporary left behind; `path` is untouched
      os.close();
      std::error_code ignored;
      std::filesystem::remove(tmp, ignored);
      throw;
    }
    os.flush();
    if (!os) {
      os.close();
      std::error_code ignored;
      std::filesystem::remove(tmp, ignored);
      throw SerializationError("writing " + tmp.string() + " failed (disk full?)");
    }
  }
  // The data must be on the device before the rename makes it visible under the final name (best
  // effort: a failed sync does not fail the write).
  io::sync_file(tmp);
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);
  if (ec) throw SerializationError("renaming " + tmp.string() + " to " + path.string() + " failed: " + ec.message());
}
/// Writes `bytes` to `path` atomically (see above).
inline void write_file_atomically(const std::filesystem::path& path, const std::string& bytes) {
  write_file_atomically(path, [&bytes](std::ostream& os) { os.write(bytes.data(), std::streamsize(bytes.size())); });
}

/// Reads a whole file. @throws SerializationError naming the file when it cannot be read.
inline std::string read_file(const std::filesystem::path& path) {
  std::ifstream is(path, std::ios::binary);
  if (!is) throw SerializationError("cannot open " + path.string());
  std::string bytes((std::istreambuf_iterator<char>(is)), std::istreambuf_iterator<char>());
  if (is.bad()) throw SerializationError("reading " + path.string() + " failed");
  return bytes;
}

/// Checks before long work that a file can later be written at `path`: creates its folder and
/// opens (then removes) a probe file beside it. @throws ConfigError naming the path when it cannot.
inline void check_writable(const std::filesystem::path& path) {
  std::error_code ec;
  if (path.has_parent_path()) std::filesystem::create_directories(path.parent_path(), ec);
  if (ec) throw ConfigError("cannot create the folder of " + path.string() + ": " + ec.message());
  const std::filesystem::path probe = path.string() + ".probe";
  {
    std::ofstream os(probe, std::ios::binary | std::ios::trunc);
    if (!os) throw ConfigError("cannot write " + path.string() + " (opening a file there failed)");
  }
  std::filesystem::remove(probe, ec);
}

}  // namespace simbelief
