// SPDX-License-Identifier: MIT
// Build-time generator: writes one exported policy header per fixture variant into argv[1].
#include "policy_fixture.hpp"

#include <simbelief/export/policy_export.hpp>

#include <cstdio>
#include <fstream>

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: %s OUTPUT_DIR\n", argv[0]);
    return 2;
  }
  for (const std::string& v : export_fixture::variants()) {
    const export_fixture::Trainer trainer = export_fixture::trained(v);
    const std::string path = std::string(argv[1]) + "/" + v + ".hpp";
    std::ofstream out(path);
    simbelief::write_policy_header(out, trainer, v);
    out.close();
    if (!out) {
      std::fprintf(stderr, "cannot write %s\n", path.c_str());
      return 1;
    }
  }
  return 0;
}
