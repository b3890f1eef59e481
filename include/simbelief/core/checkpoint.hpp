// SPDX-License-Identifier: MIT
/// @file
/// @brief Checkpoint files: a versioned container of named sections with per-section checksums,
/// written atomically (io/file.hpp: temporary file, flush, fsync, rename) so the last good file
/// survives any failure, and read back with every byte checked.
///
/// Layout (little-endian): magic "SIMBCKPT", u32 format version, u32 section count, then per
/// section: u32 name length, name, u64 payload length, u64 FNV-1a checksum of name and payload,
/// payload.
/// The section payloads are OutputArchive streams (core/serialization.hpp).
#pragma once
#include <simbelief/core/error.hpp>
#include <simbelief/io/file.hpp>

#include <algorithm>
#include <concepts>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <streambuf>
#include <string>
#include <utility>
#include <vector>

namespace simbelief {

inline constexpr std::uint32_t checkpoint_format_version = 1;

/// 64-bit FNV-1a of a byte string (detects corruption; not a cryptographic hash).
inline std::uint64_t fnv1a64(const char* bytes, std::size_t n, std::uint64_t h = 0xcbf29ce484222325ULL) {
  for (std::size_t i = 0; i < n; ++i) {
    h ^= static_cast<unsigned char>(bytes[i]);
    h *= 0x100000001b3ULL;
  }
  return h;
}
inline std::uint64_t fnv1a64(const std::string& bytes, std::uint64_t h = 0xcbf29ce484222325ULL) {
  return fnv1a64(bytes.data(), bytes.size(), h);
}
/// FNV-1a of name + payload without building the concatenation (payloads can be gigabytes).
inline std::uint64_t fnv1a64(const std::string& name, const std::string& payload) {
  return fnv1a64(payload, fnv1a64(name));
}

namespace detail {
inline constexpr std::size_t checkpoint_chunk = std::size_t(1) << 16;  // bytes per buffered read or write

/// Write side of a streamed section: forwards every byte to `target`, counting and hashing it, so
/// that a payload goes to the file as it is serialised instead of into a string first.
class HashingOutputBuffer final : public std::streambuf {
 public:
  HashingOutputBuffer(std::streambuf* target, std::uint64_t seed) : target_(target), hash_(seed), buf_(checkpoint_chunk) {
    setp(buf_.data(), buf_.data() + buf_.size());
  }
  /// Flushes the buffered bytes; false if the target refused some.
  bool finish() { return flush(); }
  std::uint64_t count() const noexcept { return count_; }
  std::uint64_t hash() const noexcept { return hash_; }

 protected:
  int_type overflow(int_type c) override {
    if (!flush()) return traits_type::eof();
    if (!traits_type::eq_int_type(c, traits_type::eof())) {
      *pptr() = traits_type::to_char_type(c);
      pbump(1);
    }
    return traits_type::not_eof(c);
  }
  int sync() override { return flush() ? 0 : -1; }
  std::streamsize xsputn(const char* s, std::streamsize n) override {
    if (std::size_t(n) < buf_.size()) return std::streambuf::xsputn(s, n);
    if (!flush()) return 0;  // a large block (a matrix): straight through
    return forward(s, n) ? n : 0;
  }

 private:
  bool forward(const char* s, std::streamsize n) {
    hash_ = fnv1a64(s, std::size_t(n), hash_);
    count_ += std::uint64_t(n);
    return target_->sputn(s, n) == n;
  }
  bool flush() {
    const std::streamsize n = pptr() - pbase();
    setp(buf_.data(), buf_.data() + buf_.size());
    return n == 0 || forward(buf_.data(), n);
  }
  std::streambuf* target_;
  std::uint64_t hash_;
  std::uint64_t count_ = 0;
  std::vector<char> buf_;
};

/// Read side of a section: the bytes [begin, begin + size) of `source`, through a buffer, as a
/// seekable stream of its own (positions 0..size), so that InputArchive can check every length
/// field against the bytes left before it allocates. A seek inside the buffered window only moves
/// the read pointer; the file is repositioned when bytes outside it are read.
class SectionInputBuffer final : public std::streambuf {
 public:
  SectionInputBuffer(std::streambuf* source, std::uint64_t begin, std::uint64_t size)
      : source_(source), begin_(begin), size_(size), buf_(checkpoint_chunk) {
    setg(buf_.data(), buf_.data(), buf_.data());
  }

 protected:
  int_type underflow() override {
    if (!detached_ && gptr() < egptr()) return traits_type::to_int_type(*gptr());
    const std::uint64_t p = position();
    const std::streamsize got = read_at(p, buf_.data(), std::min<std::uint64_t>(size_ - p, buf_.size()));
    window_start_ = p;
    window_length_ = std::uint64_t(std::max<std::streamsize>(got, 0));
    detached_ = false;
    setg(buf_.data(), buf_.data(), buf_.data() + window_length_);
    return got > 0 ? traits_type::to_int_type(*gptr()) : traits_type::eof();
  }
  std::streamsize xsgetn(char* s, std::streamsize n) override {
    std::streamsize done = detached_ ? 0 : std::min<std::streamsize>(n, egptr() - gptr());
    if (done > 0) std::memcpy(s, gptr(), std::size_t(done));  // s may be null when n is 0 (an empty vector's data())
    gbump(int(done));
    if (done < n && std::size_t(n - done) >= buf_.size()) {  // a large block: straight from the file
      const std::uint64_t p = position();
      const std::streamsize got = read_at(p, s + done, std::min<std::uint64_t>(size_ - p, std::uint64_t(n - done)));
      if (got > 0) done += got;
      detach(p + std::uint64_t(std::max<std::streamsize>(got, 0)));
      return done;
    }
    return done + std::streambuf::xsgetn(s + done, n - done);
  }
  pos_type seekoff(off_type off, std::ios_base::seekdir dir, std::ios_base::openmode) override {
    const std::int64_t base = dir == std::ios_base::beg ? 0 : dir == std::ios_base::cur ? std::int64_t(position())
                                                                                          : std::int64_t(size_);
    return seek_to(base + std::int64_t(off));
  }
  pos_type seekpos(pos_type pos, std::ios_base::openmode) override { return seek_to(std::int64_t(std::streamoff(pos))); }

 private:
  std::uint64_t position() const {
    return detached_ ? detached_position_ : window_start_ + std::uint64_t(gptr() - eback());
  }
  pos_type seek_to(std::int64_t p) {
    if (p < 0 || std::uint64_t(p) > size_) return pos_type(off_type(-1));
    const std::uint64_t q = std::uint64_t(p);
    if (window_length_ > 0 && q >= window_start_ && q <= window_start_ + window_length_) {
      detached_ = false;
      setg(buf_.data(), buf_.data() + (q - window_start_), buf_.data() + window_length_);
    } else {
      detach(q);
    }
    return pos_type(off_type(p));
  }
  void detach(std::uint64_t p) {  // the next read starts at p, from the file
    detached_ = true;
    detached_position_ = p;
    window_length_ = 0;
    setg(buf_.data(), buf_.data(), buf_.data());
  }
  std::streamsize read_at(std::uint64_t p, char* to, std::uint64_t n) {
    if (n == 0) return 0;
    const std::uint64_t at = begin_ + p;
    if (at != source_position_ &&
        source_->pubseekpos(pos_type(off_type(at)), std::ios_base::in) == pos_type(off_type(-1)))
      return 0;
    const std::streamsize got = source_->sgetn(to, std::streamsize(n));
    source_position_ = at + std::uint64_t(std::max<std::streamsize>(got, 0));
    return got;
  }
  std::streambuf* source_;
  std::uint64_t begin_, size_;
  std::uint64_t source_position_ = ~std::uint64_t(0);  // unknown: the first read seeks
  std::uint64_t window_start_ = 0, window_length_ = 0, detached_position_ = 0;
  bool detached_ = false;
  std::vector<char> buf_;
};

/// Reads bytes that live in memory, without a copy (seekable).
class MemoryInputBuffer final : public std::streambuf {
 public:
  MemoryInputBuffer(const char* data, std::size_t size) {
    char* p = const_cast<char*>(data);  // read-only: the get area is never written
    setg(p, p, p + size);
  }

 protected:
  pos_type seekoff(off_type off, std::ios_base::seekdir dir, std::ios_base::openmode) override {
    const off_type base = dir == std::ios_base::beg ? 0 : dir == std::ios_base::cur ? gptr() - eback() : egptr() - eback();
    const off_type p = base + off;
    if (p < 0 || p > egptr() - eback()) return pos_type(off_type(-1));
    setg(eback(), eback() + p, egptr());
    return pos_type(p);
  }
  pos_type seekpos(pos_type pos, std::ios_base::openmode which) override {
    return seekoff(off_type(pos), std::ios_base::beg, which);
  }
};

/// Where a section's payload lies in a checkpoint.
struct CheckpointSection {
  std::string name;
  std::uint64_t offset = 0, size = 0;
};

/// The section called `name` among `sections` (the names are unique: scan_checkpoint refuses a
/// repeated one), or nullptr.
inline const CheckpointSection* find_section(const std::vector<CheckpointSection>& sections, const std::string& name) {
  for (const auto& s : sections)
    if (s.name == name) return &s;
  return nullptr;
}

/// Parses a checkpoint of `total` bytes from `src` (at its start), checking the structure and every
/// section's checksum as it streams past; `what` names the source in errors.
/// @throws SerializationError on a wrong magic, a version mismatch, truncation or a bad checksum.
inline std::vector<CheckpointSection> scan_checkpoint(std::streambuf& src, std::uint64_t total, const std::string& what) {
  auto fail = [&what](const std::string& m) -> void { throw SerializationError("checkpoint " + what + ": " + m); };
  std::uint64_t pos = 0;
  auto take = [&](void* p, std::size_t n, const char* field) {
    if (total - pos < n || src.sgetn(static_cast<char*>(p), std::streamsize(n)) != std::streamsize(n))
      fail(std::string("truncated while reading ") + field);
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
  std::vector<CheckpointSection> sections;
  std::vector<char> chunk(checkpoint_chunk);
  for (std::uint32_t i = 0; i < count; ++i) {
    std::uint32_t len = 0;
    take(&len, 4, "a section name length");
    if (len > 4096) fail("corrupt section name length " + std::to_string(len));
    std::string name(len, '\0');
    take(name.data(), len, "a section name");
    std::uint64_t size = 0, sum = 0;
    take(&size, 8, "a section length");
    take(&sum, 8, "a section checksum");
    if (size > total - pos) fail("section '" + name + "' is truncated");
    if (find_section(sections, name) != nullptr) fail("section '" + name + "' appears twice");
    std::uint64_t hash = fnv1a64(name);
    for (std::uint64_t left = size; left > 0;) {
      const std::size_t n = std::size_t(std::min<std::uint64_t>(left, chunk.size()));
      if (src.sgetn(chunk.data(), std::streamsize(n)) != std::streamsize(n)) fail("section '" + name + "' is truncated");
      hash = fnv1a64(chunk.data(), n, hash);
      left -= n;
    }
    if (hash != sum) fail("section '" + name + "' fails its checksum (corrupt file)");
    sections.push_back({std::move(name), pos, size});
    pos += size;
  }
  if (pos != total || src.sgetc() != std::streambuf::traits_type::eof()) fail("trailing bytes after the last section");
  return sections;
}
}  // namespace detail

/// Writes a checkpoint to a seekable stream section by section. A section is either a string or
/// streamed: `fill(std::ostream&)` serialises straight into the file while its length and checksum
/// are counted, and both are written into the section's header afterwards. So a section costs no
/// memory beyond a 64 KB buffer, however large the state it holds (the replay buffers).
class CheckpointStreamWriter {
 public:
  /// Writes the header for `section_count` sections (finish() checks that many were written).
  CheckpointStreamWriter(std::ostream& os, std::uint32_t section_count) : os_(os), count_(section_count) {
    const std::uint32_t version = checkpoint_format_version;
    put("SIMBCKPT", 8);
    put(&version, 4);
    put(&count_, 4);
  }
  void section(const std::string& name, const std::string& payload) {
    begin(name);
    const std::uint64_t size = payload.size(), sum = fnv1a64(name, payload);
    put(&size, 8);
    put(&sum, 8);
    put(payload.data(), payload.size());
  }
  template <class Fill>
    requires std::invocable<Fill&, std::ostream&>
  void section(const std::string& name, Fill&& fill) {
    begin(name);
    const std::streampos sizes = os_.tellp();
    const std::uint64_t zero[2] = {0, 0};
    put(zero, 16);  // length and checksum, written once known
    detail::HashingOutputBuffer buffer(os_.rdbuf(), fnv1a64(name));
    std::ostream payload(&buffer);
    fill(static_cast<std::ostream&>(payload));
    if (!payload || !buffer.finish()) throw SerializationError("checkpoint: writing section '" + name + "' failed");
    const std::streampos end = os_.tellp();
    const std::uint64_t size = buffer.count(), sum = buffer.hash();
    if (sizes == std::streampos(-1) || end == std::streampos(-1) || !os_.seekp(sizes))
      throw SerializationError("checkpoint: the stream of section '" + name + "' cannot seek");
    put(&size, 8);
    put(&sum, 8);
    os_.seekp(end);
    if (!os_) throw SerializationError("checkpoint: writing section '" + name + "' failed");
  }
  /// Checks that every announced section was written.
  void finish() {
    if (written_ != count_)
      throw SerializationError("checkpoint: " + std::to_string(written_) + " sections written, " +
                               std::to_string(count_) + " announced");
    os_.flush();
    if (!os_) throw SerializationError("checkpoint: writing failed");
  }

 private:
  void begin(const std::string& name) {
    if (written_ == count_) throw SerializationError("checkpoint: more than " + std::to_string(count_) + " sections");
    ++written_;
    const std::uint32_t len = std::uint32_t(name.size());
    put(&len, 4);
    put(name.data(), name.size());
  }
  void put(const void* p, std::size_t n) {
    os_.write(static_cast<const char*>(p), std::streamsize(n));
    if (!os_) throw SerializationError("checkpoint: writing failed");
  }
  std::ostream& os_;
  std::uint32_t count_, written_ = 0;
};

/// Writes named sections in the checkpoint byte format to `os`.
inline void write_checkpoint(std::ostream& os, const std::vector<std::pair<std::string, std::string>>& sections) {
  CheckpointStreamWriter writer(os, std::uint32_t(sections.size()));
  for (const auto& [name, payload] : sections) writer.section(name, payload);
  writer.finish();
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
  detail::MemoryInputBuffer src(bytes.data(), bytes.size());
  std::map<std::string, std::string> sections;
  for (auto& s : detail::scan_checkpoint(src, bytes.size(), what))
    sections.emplace(std::move(s.name), bytes.substr(std::size_t(s.offset), std::size_t(s.size)));
  return sections;
}

/// Reads a checkpoint file section by section: the constructor checks the whole file (structure and
/// every checksum, streaming through it once), then each section is read from the file when asked
/// for, so loading a state costs the state's memory and a buffer, not a copy of the file.
class CheckpointReader {
 public:
  /// @throws SerializationError naming the file when it cannot be read or fails a check.
  explicit CheckpointReader(const std::filesystem::path& path) : what_(path.string()), file_(path, std::ios::binary) {
    if (!file_) throw SerializationError("cannot open " + what_);
    std::error_code ec;
    const std::uintmax_t total = std::filesystem::file_size(path, ec);
    if (ec) throw SerializationError("cannot read the size of " + what_ + ": " + ec.message());
    sections_ = detail::scan_checkpoint(*file_.rdbuf(), total, what_);
  }
  bool contains(const std::string& name) const { return detail::find_section(sections_, name) != nullptr; }
  /// A whole section as a string (small sections: the config, the results log).
  std::string text(const std::string& name) {
    const detail::CheckpointSection& s = seek(name);
    std::string out(std::size_t(s.size), '\0');
    if (file_.rdbuf()->sgetn(out.data(), std::streamsize(s.size)) != std::streamsize(s.size))
      throw SerializationError("checkpoint " + what_ + ": reading section '" + name + "' failed");
    return out;
  }
  /// Calls read(std::istream&) on a section's bytes, read from the file as they are consumed.
  template <class Read>
    requires std::invocable<Read&, std::istream&>
  void read(const std::string& name, Read&& read) {
    const detail::CheckpointSection& s = seek(name);
    detail::SectionInputBuffer buffer(file_.rdbuf(), s.offset, s.size);
    std::istream is(&buffer);
    read(is);
  }

 private:
  const detail::CheckpointSection& seek(const std::string& name) {
    const detail::CheckpointSection* s = detail::find_section(sections_, name);
    if (s == nullptr) throw SerializationError("checkpoint " + what_ + ": it has no section '" + name + "'");
    if (file_.rdbuf()->pubseekpos(std::streampos(std::streamoff(s->offset)), std::ios::in) ==
        std::streampos(std::streamoff(-1)))
      throw SerializationError("checkpoint " + what_ + ": cannot seek to section '" + name + "'");
    return *s;
  }
  std::string what_;
  std::ifstream file_;
  std::vector<detail::CheckpointSection> sections_;
};

/// Writes a checkpoint file atomically, streaming the sections (no encoded copy in memory).
inline void write_checkpoint_atomically(const std::filesystem::path& path,
                                        const std::vector<std::pair<std::string, std::string>>& sections) {
  write_file_atomically(path, [&sections](std::ostream& os) { write_checkpoint(os, sections); });
}

}  // namespace simbelief
