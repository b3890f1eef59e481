// SPDX-License-Identifier: MIT
/// @file
/// @brief Checkpoint files: a versioned container of named sections with per-section checksums,
/// written atomically (temporary file, flush, fsync, rename) so the last good file survives any
/// failure, and read back with every byte checked.
///
/// Layout (little-endian): magic "SIMBCKPT", u32 format version, u32 section count, then per
/// section: u32 name length, name, u64 payload length, u64 FNV-1a checksum of name and payload,
/// payload.
/// The section payloads are OutputArchive streams (core/serialization.hpp).
#pragma once
#include <simbelief/core/error.hpp>

#include <concepts>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include <fcntl.h>
#include <unistd.h>

namespace simbelief {

inline constexpr std::uint32_t checkpoint_format_version = 1;

/// 64-bit FNV-1a of a byte string (detects corruption; not a cryptographic hash).
inline std::uint64_t fnv1a64(const std::string& bytes, std::uint64_t h = 0xcbf29ce484222325ULL) {
  for (unsigned char c : bytes) {
    h ^= c;
    h *= 0x100000001b3ULL;
  }
  return h;
}
/// FNV-1a of name + payload without building the concatenation (payloads can be gigabytes).
inline std::uint64_t fnv1a64(const std::string& name, const std::string& payload) {
  return fnv1a64(payload, fnv1a64(name));
}

/// Writes named sections in the checkpoint byte format to `os`.
inline void write_checkpoint(std::ostream& os, const std::vector<std::pair<std::string, std::string>>& sections) {
  auto put = [&os](const void* p, std::size_t n) { os.write(static_cast<const char*>(p), std::streamsize(n)); };
  const std::uint32_t version = checkpoint_format_version, count = std::uint32_t(sections.size());
  put("SIMBCKPT", 8);
  put(&version, 4);
  put(&count, 4);
  for (const auto& [name, payload] : sections) {
    const std::uint32_t len = std::uint32_t(name.size());
    const std::uint64_t size = payload.size(), sum = fnv1a64(name, payload);
    put(&len, 4);
    put(name.data(), name.size());
    put(&size, 8);
    put(&sum, 8);
    put(payload.data(), payload.size());
  }
}

/// Serialises named sections into the checkpoint byte format.
inline std::string encode_checkpoint(const std::vector<std::pair<std::string, std::string>>& sections) {
  std::ostringstream os;
  write_checkpoint(os, sections);
  return std::move(os).str();
}

/// Parses and verifies checkpoint bytes; `what` names the source in errors.
/// @throws SerializationError on a wrong magic, a version mismatch, truncation or a bad checksum.
inline std::map<std::string, std::string> decode_checkpoint(const std::string& bytes, const std::string& what) {
  auto fail = [&what](const std::string& m) -> void { throw SerializationError("checkpoint " + what + ": " + m); };
  std::size_t pos = 0;
  auto take = [&](void* p, std::size_t n, const char* field) {
    if (bytes.size() - pos < n) fail(std::string("truncated while reading ") + field);
    std::memcpy(p, bytes.data() + pos, n);
    pos += n;
  };
  char magic[8];
  take(magic, 8, "the magic number");
  if (std::memcmp(magic, "SIMBCKPT", 8) != 0) fail("not a simbelief checkpoint (bad magic number)");
  std::uint32_t version = 0, count = 0;
  take(&version, 4, "the format version");
  if (version != checkpoint_format_version)
    fail("format version " + std::to_string(version) + " is not supported (this build reads version " +
         std::to_string(checkpoint_format_version) + ")");
  take(&count, 4, "the section count");
  if (count > 100000) fail("corrupt section count " + std::to_string(count));
  std::map<std::string, std::string> sections;
  for (std::uint32_t i = 0; i < count; ++i) {
    std::uint32_t len = 0;
    take(&len, 4, "a section name length");
    if (len > 4096) fail("corrupt section name length " + std::to_string(len));
    std::string name(len, '\0');
    take(name.data(), len, "a section name");
    std::uint64_t size = 0, sum = 0;
    take(&size, 8, "a section length");
    take(&sum, 8, "a section checksum");
    if (size > bytes.size() - pos) fail("section '" + name + "' is truncated");
    std::string payload = bytes.substr(pos, std::size_t(size));
    pos += std::size_t(size);
    if (fnv1a64(name, payload) != sum) fail("section '" + name + "' fails its checksum (corrupt file)");
    sections.emplace(std::move(name), std::move(payload));
  }
  if (pos != bytes.size()) fail("trailing bytes after the last section");
  return sections;
}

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
    write(static_cast<std::ostream&>(os));
    os.flush();
    if (!os) {
      os.close();
      std::error_code ignored;
      std::filesystem::remove(tmp, ignored);
      throw SerializationError("writing " + tmp.string() + " failed (disk full?)");
    }
  }
  // fsync the data before the rename makes it visible under the final name.
  const int fd = ::open(tmp.c_str(), O_RDONLY);
  if (fd >= 0) {
    ::fsync(fd);
    ::close(fd);
  }
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);
  if (ec) throw SerializationError("renaming " + tmp.string() + " to " + path.string() + " failed: " + ec.message());
}
/// Writes `bytes` to `path` atomically (see above).
inline void write_file_atomically(const std::filesystem::path& path, const std::string& bytes) {
  write_file_atomically(path, [&bytes](std::ostream& os) { os.write(bytes.data(), std::streamsize(bytes.size())); });
}
/// Writes a checkpoint file atomically, streaming the sections (no encoded copy in memory).
inline void write_checkpoint_atomically(const std::filesystem::path& path,
                                        const std::vector<std::pair<std::string, std::string>>& sections) {
  write_file_atomically(path, [&sections](std::ostream& os) { write_checkpoint(os, sections); });
}

/// Reads a whole file. @throws SerializationError naming the file when it cannot be read.
inline std::string read_file(const std::filesystem::path& path) {
  std::ifstream is(path, std::ios::binary);
  if (!is) throw SerializationError("cannot open " + path.string());
  std::string bytes((std::istreambuf_iterator<char>(is)), std::istreambuf_iterator<char>());
  if (is.bad()) throw SerializationError("reading " + path.string() + " failed");
  return bytes;
}

}  // namespace simbelief
