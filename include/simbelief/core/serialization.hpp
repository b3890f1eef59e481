// SPDX-License-Identifier: MIT
/// @file
/// @brief OutputArchive / InputArchive: a tagged, named binary stream for complete component state.
///
/// Every stateful component has `template <class Archive> void serialize(Archive& ar)` that calls
/// `ar("name", member)` for each member; the same function writes (OutputArchive) and reads
/// (InputArchive). Each entry carries its name, a type tag and its shape, so a reader detects a
/// truncated stream, a renamed or reordered field and a shape mismatch, and names the field in the
/// error. Readers never modify a value unless the whole entry was read successfully.
#pragma once
#include <simbelief/core/error.hpp>
#include <simbelief/core/types.hpp>

#include <algorithm>
#include <concepts>
#include <cstdint>
#include <istream>
#include <ostream>
#include <sstream>
#include <string>
#include <type_traits>
#include <vector>

namespace simbelief {

namespace detail {
enum class ArchiveTag : std::uint8_t { i64 = 1, u64, f32, f64, boolean, matrix_f32, matrix_f64, vec_i64, vec_f64, object, vec_u8 };

template <class T>
constexpr ArchiveTag scalar_tag() {
  if constexpr (std::same_as<T, bool>) return ArchiveTag::boolean;
  else if constexpr (std::same_as<T, float>) return ArchiveTag::f32;
  else if constexpr (std::same_as<T, double>) return ArchiveTag::f64;
  else if constexpr (std::is_signed_v<T>) return ArchiveTag::i64;
  else return ArchiveTag::u64;
}

template <class T>
concept EigenDense = requires { typename T::Scalar; T::RowsAtCompileTime; } &&
                     std::derived_from<T, Eigen::PlainObjectBase<T>>;

template <class T>
concept IntegerVector = requires(T v) {
  typename T::value_type;
  v.size();
  v.data();
} && std::is_integral_v<typename T::value_type>;

template <class T, class Archive>
concept SelfSerializable = requires(T& t, Archive& ar) { t.serialize(ar); };
}  // namespace detail

/// Writes named entries to a binary stream.
class OutputArchive {
 public:
  explicit OutputArchive(std::ostream& os) : os_(os) {}

  template <class T>
  void operator()(const char* name, const T& value) {
    if constexpr (std::same_as<T, Rng>) {
      // The standard engine's textual state is exact and portable across standard libraries.
      std::ostringstream text;
      text << value;
      const std::string s = text.str();
      (*this)(name, std::vector<std::uint8_t>(s.begin(), s.end()));
    } else if constexpr (std::is_arithmetic_v<T> || std::is_enum_v<T>) {
      using U = std::conditional_t<std::is_enum_v<T>, std::int64_t, T>;
      using Stored = std::conditional_t<std::floating_point<U> || std::same_as<U, bool>, U,
                                        std::conditional_t<std::is_signed_v<U>, std::int64_t, std::uint64_t>>;
      header(name, detail::scalar_tag<Stored>());
      const Stored s = static_cast<Stored>(value);
      raw(&s, sizeof(s));
    } else if constexpr (detail::EigenDense<T>) {
      using S = typename T::Scalar;
      static_assert(std::same_as<S, float> || std::same_as<S, double>, "only float/double matrices");
      header(name, std::same_as<S, float> ? detail::ArchiveTag::matrix_f32 : detail::ArchiveTag::matrix_f64);
      const std::int64_t rows = value.rows(), cols = value.cols();
      raw(&rows, sizeof(rows));
      raw(&cols, sizeof(cols));
      raw(value.data(), sizeof(S) * static_cast<std::size_t>(value.size()));
    } else if constexpr (std::same_as<T, std::vector<double>>) {
      header(name, detail::ArchiveTag::vec_f64);
      const std::int64_t n = static_cast<std::int64_t>(value.size());
      raw(&n, sizeof(n));
      raw(value.data(), sizeof(double) * value.size());
    } else if constexpr (std::same_as<T, std::vector<std::uint8_t>>) {
      header(name, detail::ArchiveTag::vec_u8);
      const std::int64_t n = static_cast<std::int64_t>(value.size());
      raw(&n, sizeof(n));
      raw(value.data(), value.size());
    } else if constexpr (detail::IntegerVector<T>) {  // std::vector of integers
      header(name, detail::ArchiveTag::vec_i64);
      const std::int64_t n = static_cast<std::int64_t>(value.size());
      raw(&n, sizeof(n));
      for (const auto& x : value) {
        const std::int64_t v = static_cast<std::int64_t>(x);
        raw(&v, sizeof(v));
      }
    } else {
      header(name, detail::ArchiveTag::object);
      const_cast<T&>(value).serialize(*this);  // serialize() is shared by reader and writer
    }
  }

 private:
  void header(const char* name, detail::ArchiveTag tag) {
    const std::string n(name);
    const std::uint32_t len = static_cast<std::uint32_t>(n.size());
    raw(&len, sizeof(len));
    raw(n.data(), n.size());
    raw(&tag, sizeof(tag));
  }
  void raw(const void* p, std::size_t bytes) {
    os_.write(static_cast<const char*>(p), static_cast<std::streamsize>(bytes));
    if (!os_) throw SerializationError("OutputArchive: write failed");
  }
  std::ostream& os_;
};

/// Reads entries written by OutputArchive, checking names, tags and shapes.
class InputArchive {
 public:
  explicit InputArchive(std::istream& is) : is_(is) {}

  template <class T>
  void operator()(const char* name, T& value) {
    if constexpr (std::same_as<T, Rng>) {
      std::vector<std::uint8_t> bytes;
      (*this)(name, bytes);
      std::istringstream text(std::string(bytes.begin(), bytes.end()));
      Rng restored;
      text >> restored;
      if (!text) fail(name, "does not hold a valid random-engine state");
      value = restored;
    } else if constexpr (std::is_arithmetic_v<T> || std::is_enum_v<T>) {
      using U = std::conditional_t<std::is_enum_v<T>, std::int64_t, T>;
      using Stored = std::conditional_t<std::floating_point<U> || std::same_as<U, bool>, U,
                                        std::conditional_t<std::is_signed_v<U>, std::int64_t, std::uint64_t>>;
      header(name, detail::scalar_tag<Stored>());
      Stored s{};
      raw(&s, sizeof(s), name);
      value = static_cast<T>(s);
    } else if constexpr (detail::EigenDense<T>) {
      using S = typename T::Scalar;
      header(name, std::same_as<S, float> ? detail::ArchiveTag::matrix_f32 : detail::ArchiveTag::matrix_f64);
      std::int64_t rows = 0, cols = 0;
      raw(&rows, sizeof(rows), name);
      raw(&cols, sizeof(cols), name);
      if (rows < 0 || cols < 0 || (cols != 0 && rows > max_elements / cols))
        fail(name, "has an invalid shape " + std::to_string(rows) + "x" + std::to_string(cols));
      require_payload(name, std::uint64_t(rows) * std::uint64_t(cols), sizeof(S));
      const bool fixed_shape_mismatch = value.size() != 0 && (rows != value.rows() || cols != value.cols());
      if (fixed_shape_mismatch)
        fail(name, "has shape " + std::to_string(rows) + "x" + std::to_string(cols) + ", expected " +
                       std::to_string(value.rows()) + "x" + std::to_string(value.cols()));
      if ((T::RowsAtCompileTime != Eigen::Dynamic && rows != T::RowsAtCompileTime) ||
          (T::ColsAtCompileTime != Eigen::Dynamic && cols != T::ColsAtCompileTime))
        fail(name, "does not match the fixed compile-time shape");
      T tmp(rows, cols);
      raw(tmp.data(), sizeof(S) * static_cast<std::size_t>(tmp.size()), name);
      value = std::move(tmp);
    } else if constexpr (std::same_as<T, std::vector<double>> || std::same_as<T, std::vector<std::uint8_t>>) {
      header(name, std::same_as<T, std::vector<double>> ? detail::ArchiveTag::vec_f64 : detail::ArchiveTag::vec_u8);
      std::int64_t n = 0;
      raw(&n, sizeof(n), name);
      if (n < 0 || n > max_elements) fail(name, "has an invalid length " + std::to_string(n));
      require_payload(name, std::uint64_t(n), sizeof(typename T::value_type));
      T tmp(static_cast<std::size_t>(n));
      raw(tmp.data(), sizeof(typename T::value_type) * tmp.size(), name);
      value = std::move(tmp);
    } else if constexpr (detail::IntegerVector<T>) {
      header(name, detail::ArchiveTag::vec_i64);
      std::int64_t n = 0;
      raw(&n, sizeof(n), name);
      if (n < 0 || n > max_elements) fail(name, "has an invalid length " + std::to_string(n));
      require_payload(name, std::uint64_t(n), sizeof(std::int64_t));
      T tmp(static_cast<std::size_t>(n));
      for (auto& x : tmp) {
        std::int64_t v = 0;
        raw(&v, sizeof(v), name);
        x = static_cast<typename T::value_type>(v);
      }
      value = std::move(tmp);
    } else {
      header(name, detail::ArchiveTag::object);
      value.serialize(*this);
    }
  }

 private:
  static constexpr std::int64_t max_elements = std::int64_t(1) << 40;

  // Refuses a length field that claims more bytes than the stream still holds, before anything is
  // allocated for it (a corrupt 10^12 must not become a 4 TB allocation). Streams that cannot tell
  // their size (not seekable) are read as they come and fail as truncated.
  void require_payload(const std::string& name, std::uint64_t count, std::size_t element_bytes) {
    const std::streampos here = is_.tellg();
    if (here == std::streampos(-1)) return;
    is_.seekg(0, std::ios::end);
    const std::streampos end = is_.tellg();
    is_.seekg(here);
    if (end == std::streampos(-1) || !is_) {
      is_.clear();
      is_.seekg(here);
      return;
    }
    const std::uint64_t left = std::uint64_t(std::streamoff(end - here));
    if (count > left / std::max<std::size_t>(element_bytes, 1))
      fail(name, "claims " + std::to_string(count) + " elements of " + std::to_string(element_bytes) +
                     " bytes, but only " + std::to_string(left) + " bytes are left (corrupt length)");
  }
  [[noreturn]] void fail(const std::string& name, const std::string& what) {
    throw SerializationError("InputArchive: entry '" + name + "' " + what);
  }
  void header(const char* name, detail::ArchiveTag tag) {
    std::uint32_t len = 0;
    raw(&len, sizeof(len), name);
    if (len > 4096) fail(name, "is corrupt (name length " + std::to_string(len) + ")");
    std::string found(len, '\0');
    raw(found.data(), len, name);
    if (found != name) fail(name, "expected, found '" + found + "'");
    detail::ArchiveTag t{};
    raw(&t, sizeof(t), name);
    if (t != tag) fail(name, "has type tag " + std::to_string(int(t)) + ", expected " + std::to_string(int(tag)));
  }
  void raw(void* p, std::size_t bytes, const std::string& name) {
    is_.read(static_cast<char*>(p), static_cast<std::streamsize>(bytes));
    if (static_cast<std::size_t>(is_.gcount()) != bytes) fail(name, "is truncated");
  }
  std::istream& is_;
};

}  // namespace simbelief
