// SPDX-License-Identifier: MIT
/// @file
/// @brief What a run asks of its process and terminal: the peak resident set size and whether a
/// stream is a terminal (POSIX; the only such calls outside io/file.hpp).
#pragma once
#include <cstdio>

#include <sys/resource.h>
#include <unistd.h>

namespace simbelief {

/// The process's peak resident set size so far in bytes, -1 when unknown (getrusage reports
/// kilobytes on Linux and bytes on macOS).
inline long long peak_rss_bytes() noexcept {
  rusage usage{};
  if (::getrusage(RUSAGE_SELF, &usage) != 0) return -1;
#if defined(__APPLE__)
  return static_cast<long long>(usage.ru_maxrss);
#else
  return static_cast<long long>(usage.ru_maxrss) * 1024;
#endif
}

/// Whether `stream` is a terminal (a live progress line then overwrites itself).
inline bool is_terminal(std::FILE* stream) noexcept { return ::isatty(::fileno(stream)) != 0; }

}  // namespace simbelief
