#pragma once
// Fitted mesh capsules cached on disk, keyed by the mesh file's content, its scale, the fit options
// and the fitter's version: <cache dir>/mesh-capsules/<key>.json. A changed mesh gets a new key;
// stale files are never read (delete the folder to reclaim space).

#include "capstack/fitting/mesh_capsule_fit.hpp"

#include <Eigen/Core>

#include <string>

namespace capstack::fitting {

// $CAPSTACK_CACHE_DIR, else $XDG_CACHE_HOME/capstack, else $HOME/.cache/capstack, else "" (no cache).
std::string defaultCacheDir();

struct CachedFit {
  MeshFit fit;
  bool from_cache = false;
};

// Loads the mesh and fits it, or reads the cached result when the key matches. cache_dir "" turns
// the cache off; a cache that cannot be written is skipped silently (the fit is still returned).
// Throws model::ModelError "<path>: <reason>" for a missing or unreadable mesh.
CachedFit fitMeshFile(const std::string& path, const Eigen::Vector3d& scale, const FitOptions& options,
                      const std::string& cache_dir);

}  // namespace capstack::fitting
