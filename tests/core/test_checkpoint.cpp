// SPDX-License-Identifier: MIT
// core/checkpoint.hpp: checkpoint encoding, the streamed writer and the section-by-section reader, and the
// atomic file writes they go through (io/file.hpp).
#include <doctest/doctest.h>
#include <simbelief/core/checkpoint.hpp>
#include <simbelief/core/serialization.hpp>
#include <simbelief/io/file.hpp>

#include <cstdint>
#include <cstring>
#include <filesystem>
#include <sstream>
#include <string>
#include <vector>

#include <unistd.h>

namespace sb = simbelief;

TEST_CASE("checkpoint files: atomic write keeps the last good file; every corruption is detected") {
  namespace fs = std::filesystem;
  const fs::path dir = fs::temp_directory_path() / ("simbelief_ckpt_test_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  const fs::path file = dir / "state.ckpt";
  const std::string good = sb::encode_checkpoint({{"a", "first payload"}, {"b", std::string(1000, 'x')}});
  sb::write_file_atomically(file, good);
  CHECK(sb::read_file(file) == good);
  const auto sections = sb::decode_checkpoint(sb::read_file(file), file.string());
  CHECK(sections.at("a") == "first payload");
  CHECK(sections.at("b").size() == 1000);
  // A failing write (the temporary path is a folder) throws and leaves the good file intact.
  fs::create_directories(dir / "state.ckpt.tmp");
  CHECK_THROWS_AS(sb::write_file_atomically(file, sb::encode_checkpoint({{"a", "second"}})), sb::SerializationError);
  CHECK(sb::read_file(file) == good);
  fs::remove_all(dir / "state.ckpt.tmp");
  // The streamed writer gives the encoded bytes (without building them), and fails the same way.
  const fs::path streamed = dir / "streamed.ckpt";
  sb::write_checkpoint_atomically(streamed, {{"a", "first payload"}, {"b", std::string(1000, 'x')}});
  CHECK(sb::read_file(streamed) == good);
  fs::create_directories(dir / "streamed.ckpt.tmp");
  CHECK_THROWS_AS(sb::write_checkpoint_atomically(streamed, {{"a", "second"}}), sb::SerializationError);
  CHECK(sb::read_file(streamed) == good);
  fs::remove_all(dir / "streamed.ckpt.tmp");
  // FNV-1a 64: the published value of "a"; the two-part form equals the hash of the concatenation.
  CHECK(sb::fnv1a64(std::string("a")) == 0xaf63dc4c8601ec8cULL);
  CHECK(sb::fnv1a64(std::string("trainer"), std::string("payload")) == sb::fnv1a64(std::string("trainerpayload")));
  // Every single-byte truncation and a flipped byte in each region are rejected.
  for (std::size_t cut = 0; cut < good.size(); cut += 97)
    CHECK_THROWS_AS(sb::decode_checkpoint(good.substr(0, cut), "cut"), sb::SerializationError);
  for (std::size_t at : {std::size_t(0), std::size_t(9), std::size_t(20), good.size() - 1}) {
    std::string bad = good;
    bad[at] = char(bad[at] ^ 0x5a);
    CHECK_THROWS_AS(sb::decode_checkpoint(bad, "flip"), sb::SerializationError);
  }
  CHECK_THROWS_AS(sb::read_file(dir / "missing.ckpt"), sb::SerializationError);
  fs::remove_all(dir);
}

TEST_CASE("checkpoint files: streamed sections and the section-by-section reader") {
  namespace fs = std::filesystem;
  const fs::path dir = fs::temp_directory_path() / ("simbelief_ckpt_stream_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  // A payload of small writes and blocks larger than the writer's 64 KB buffer (both paths through it).
  std::string big;
  for (long i = 0; i < 300000; ++i) big.push_back(char('a' + (i * 7919) % 26));
  auto fill = [&big](std::ostream& os) {
    os.write(big.data(), 10);
    os << 'x';
    os.write(big.data() + 11, 70000);  // straight through
    os.write(big.data() + 70011, std::streamsize(big.size() - 70011 - 5));
    for (std::size_t i = big.size() - 5; i < big.size(); ++i) os.put(big[i]);
  };
  std::string expected_big = big;
  expected_big[10] = 'x';
  const std::string expected = sb::encode_checkpoint({{"config", "{}"}, {"trainer", expected_big}, {"results", "log"}});
  const fs::path file = dir / "state.ckpt";
  sb::write_file_atomically(file, [&](std::ostream& os) {
    sb::CheckpointStreamWriter writer(os, 3);
    writer.section("config", std::string("{}"));
    writer.section("trainer", fill);
    writer.section("results", std::string("log"));
    writer.finish();
  });
  CHECK(sb::read_file(file) == expected);  // the same bytes as the in-memory encoding

  sb::CheckpointReader reader(file);
  CHECK(reader.contains("trainer"));
  CHECK_FALSE(reader.contains("train"));
  CHECK(reader.text("results") == "log");
  CHECK(reader.text("config") == "{}");
  std::string back;
  reader.read("trainer", [&](std::istream& is) {  // small reads, a large block, then the rest bytewise
    char head[7];
    is.read(head, 7);
    back.append(head, 7);
    std::string block(100000, '\0');
    is.read(block.data(), std::streamsize(block.size()));
    back += block;
    for (int c; (c = is.get()) != EOF;) back.push_back(char(c));
  });
  CHECK(back == expected_big);
  reader.read("trainer", [&](std::istream& is) {  // a section is a seekable stream of its own
    is.seekg(0, std::ios::end);
    CHECK(std::size_t(is.tellg()) == expected_big.size());
    is.seekg(5);
    CHECK(is.get() == expected_big[5]);
    is.seekg(200000);  // outside the buffered window
    CHECK(is.get() == expected_big[200000]);
    is.seekg(3);
    CHECK(is.get() == expected_big[3]);
    CHECK(std::size_t(is.tellg()) == 4);
  });
  CHECK(reader.text("config") == "{}");  // sections in any order, again
  CHECK_THROWS_WITH_AS(reader.text("missing"), doctest::Contains("no section 'missing'"), sb::SerializationError);

  // The writer refuses a wrong section count and leaves no file; every cut and a flipped payload
  // byte make the reader's constructor throw (it checks the whole file before any section is read).
  const fs::path other = dir / "other.ckpt";
  CHECK_THROWS_AS(sb::write_file_atomically(other,
                                            [](std::ostream& os) {
                                              sb::CheckpointStreamWriter writer(os, 2);
                                              writer.section("a", std::string("x"));
                                              writer.finish();
                                            }),
                  sb::SerializationError);
  CHECK_FALSE(fs::exists(other));
  CHECK_FALSE(fs::exists(dir / "other.ckpt.tmp"));
  for (std::size_t cut : {std::size_t(0), std::size_t(7), std::size_t(30), expected.size() / 2, expected.size() - 1}) {
    sb::write_file_atomically(other, expected.substr(0, cut));
    CHECK_THROWS_AS(sb::CheckpointReader{other}, sb::SerializationError);
  }
  std::string flipped = expected;
  flipped[expected.size() / 2] = char(flipped[expected.size() / 2] ^ 0x21);
  sb::write_file_atomically(other, flipped);
  CHECK_THROWS_WITH_AS(sb::CheckpointReader{other}, doctest::Contains("section 'trainer' fails its checksum"),
                       sb::SerializationError);
  sb::write_file_atomically(other, expected + "z");
  CHECK_THROWS_WITH_AS(sb::CheckpointReader{other}, doctest::Contains("trailing bytes"), sb::SerializationError);
  CHECK_THROWS_AS(sb::CheckpointReader{dir / "missing.ckpt"}, sb::SerializationError);
  // A length field that passes the checksum (a crafted file) is still checked against the bytes
  // left in the section before anything is allocated.
  std::ostringstream entry;
  {
    sb::OutputArchive ar(entry);
    ar("v", std::vector<double>{1, 2, 3});
  }
  std::string crafted = entry.str();
  const std::int64_t huge = std::int64_t(1) << 30;
  std::memcpy(crafted.data() + 6, &huge, sizeof huge);  // u32 name length, "v", tag, then the count
  sb::write_file_atomically(other, sb::encode_checkpoint({{"state", crafted}}));
  sb::CheckpointReader crafted_reader(other);
  CHECK_THROWS_WITH_AS(crafted_reader.read("state",
                                           [](std::istream& is) {
                                             sb::InputArchive ar(is);
                                             std::vector<double> v;
                                             ar("v", v);
                                           }),
                       doctest::Contains("bytes are left"), sb::SerializationError);
  const std::string twice = sb::encode_checkpoint({{"a", "1"}, {"a", "2"}});
  CHECK_THROWS_WITH_AS(sb::decode_checkpoint(twice, "memory"), doctest::Contains("appears twice"), sb::SerializationError);
  fs::remove_all(dir);
}
