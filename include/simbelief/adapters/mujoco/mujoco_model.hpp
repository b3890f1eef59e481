// SPDX-License-Identifier: MIT
/// @file
/// @brief MujocoSim: an owning, deep-copyable mjModel + mjData pair, loaded from an MJCF string
/// through MuJoCo's in-memory VFS or from a file (docs/environments.md §2, §7).
///
/// Needs the `simbelief::mujoco` CMake target (configure with -DSIMBELIEF_WITH_MUJOCO=ON), which links
/// MuJoCo >= 2.2 and defines SIMBELIEF_WITH_MUJOCO=1.
///
/// A copy owns its own model (mj_copyModel) and data (mj_copyData), so copies share nothing: an
/// environment whose physics parameters were randomised copies its randomised model. Nothing here calls
/// mj_setConst: writing `body_mass`, `body_inertia`, `dof_damping` or `geom_friction` changes the
/// next step and leaves the derived constants as compiled (the reference's behaviour, §2).
#pragma once
#include <simbelief/core/error.hpp>

#include <mujoco/mujoco.h>

#include <cstring>
#include <memory>
#include <stdexcept>
#include <string>
#include <utility>

namespace simbelief {

/// Thrown when MuJoCo cannot load or compile a model.
class MujocoError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Owns one compiled mjModel and one mjData of it. Deep copy; move leaves the source empty.
class MujocoSim {
 public:
  /// Compiles `xml` (MJCF text) from memory. `name` is the file name inside the VFS and appears in
  /// MuJoCo's error messages. Throws MujocoError with MuJoCo's message if it does not compile.
  static MujocoSim from_string(const std::string& xml, const std::string& name = "model.xml") {
    auto vfs = std::make_unique<mjVFS>();  // ~2 MB of file-name table: never on the stack
    mj_defaultVFS(vfs.get());
    if (mj_makeEmptyFileVFS(vfs.get(), name.c_str(), static_cast<int>(xml.size())) != 0) {
      mj_deleteVFS(vfs.get());
      throw MujocoError("MujocoSim: cannot create the in-memory file '" + name + "'");
    }
    const int slot = mj_findFileVFS(vfs.get(), name.c_str());
    std::memcpy(vfs->filedata[slot], xml.data(), xml.size());
    char err[1000] = "";
    mjModel* m = mj_loadXML(name.c_str(), vfs.get(), err, sizeof err);
    mj_deleteVFS(vfs.get());
    if (m == nullptr) throw MujocoError("MujocoSim: cannot load the embedded model '" + name + "': " + err);
    return MujocoSim(m);
  }

  /// Compiles the MJCF (or URDF) file at `path`. Throws MujocoError with MuJoCo's message.
  static MujocoSim from_file(const std::string& path) {
    char err[1000] = "";
    mjModel* m = mj_loadXML(path.c_str(), nullptr, err, sizeof err);
    if (m == nullptr) throw MujocoError("MujocoSim: cannot load the model file '" + path + "': " + err);
    return MujocoSim(m);
  }

  MujocoSim(const MujocoSim& other) { copy_from(other); }
  MujocoSim& operator=(const MujocoSim& other) {
    if (this != &other) {
      MujocoSim tmp(other);
      swap(tmp);
    }
    return *this;
  }
  MujocoSim(MujocoSim&& other) noexcept { swap(other); }
  MujocoSim& operator=(MujocoSim&& other) noexcept {
    swap(other);
    return *this;
  }
  ~MujocoSim() {
    if (data_ != nullptr) mj_deleteData(data_);
    if (model_ != nullptr) mj_deleteModel(model_);
  }

  void swap(MujocoSim& other) noexcept {
    std::swap(model_, other.model_);
    std::swap(data_, other.data_);
  }

  mjModel* model() { return model_; }
  const mjModel* model() const { return model_; }
  mjData* data() { return data_; }
  const mjData* data() const { return data_; }

  /// Id of the named body; throws MujocoError if the model has none of that name.
  int body_id(const char* name) const {
    const int id = mj_name2id(model_, mjOBJ_BODY, name);
    if (id < 0) throw MujocoError(std::string("MujocoSim: the model has no body named '") + name + "'");
    return id;
  }

 private:
  explicit MujocoSim(mjModel* m) : model_(m), data_(mj_makeData(m)) {
    if (data_ == nullptr) {
      mj_deleteModel(model_);
      model_ = nullptr;
      throw MujocoError("MujocoSim: mj_makeData failed");
    }
  }

  void copy_from(const MujocoSim& other) {
    if (other.model_ == nullptr) return;
    model_ = mj_copyModel(nullptr, other.model_);
    if (model_ == nullptr) throw MujocoError("MujocoSim: mj_copyModel failed");
    data_ = mj_makeData(model_);
    if (data_ == nullptr) {
      mj_deleteModel(model_);
      model_ = nullptr;
      throw MujocoError("MujocoSim: mj_makeData failed");
    }
    mj_copyData(data_, model_, other.data_);
  }

  mjModel* model_ = nullptr;
  mjData* data_ = nullptr;
};

namespace detail {
/// The embedded model, or the user's file when `path` is not empty.
inline MujocoSim load_mujoco_model(const std::string& path, const char* embedded_xml, const char* vfs_name) {
  return path.empty() ? MujocoSim::from_string(embedded_xml, vfs_name) : MujocoSim::from_file(path);
}

/// Throws ConfigError naming `where`'s model_path unless the loaded model has the expected sizes.
inline void require_model_sizes(const MujocoSim& sim, const char* where, const std::string& path, int nq, int nv,
                                int nu) {
  const mjModel* m = sim.model();
  if (m->nq != nq || m->nv != nv || m->nu != nu) {
    throw ConfigError(std::string(where) + ": model_path must name a model with nq = " + std::to_string(nq) +
                      ", nv = " + std::to_string(nv) + ", nu = " + std::to_string(nu) + ", got '" + path +
                      "' with nq = " + std::to_string(m->nq) + ", nv = " + std::to_string(m->nv) +
                      ", nu = " + std::to_string(m->nu));
  }
}
}  // namespace detail

}  // namespace simbelief
