#pragma once
/// @file
/// Scoring a model against the true objects of a scene (`insitu evaluate`, contract §3, and
/// report.json's per-scan coverage).
///
///  - coverage: the fraction of the observable true surface (surface_sampler.h defines
///    observable) that has a model point within tolerance_m: observable samples with a model
///    point within tolerance_m (kd-tree, inclusive), over all observable samples.
///  - accuracy: for every model point, its EXACT distance to the nearest true object surface
///    (World::distance_to_surface_m: point-to-triangle for boxes and meshes, analytic for
///    spheres and cylinders; not to the nearest sample), summarised by mean, 95th percentile
///    and maximum. All model points count, wherever they are.
///  - precision: the fraction of model points within tolerance_m of the true surface.

#include <array>
#include <cstddef>
#include <string>

#include <nlohmann/json.hpp>

#include "kernels/kdtree.h"
#include "kernels/parallel.h"
#include "pipeline/sim/surface_sampler.h"
#include "pipeline/sim/world.h"
#include "schemas/point_set.h"
#include "schemas/scene.h"

namespace insitu {

struct EvaluateConfig {
  double tolerance_m = 0.005;  ///< `--tolerance-m`
  SurfaceSamplingConfig sampling;

  /// Returns false and names the offending key in *error if a value is out of range.
  bool is_valid(std::string* error) const;
};

/// The scores. NaN marks a value that does not exist (accuracy of an empty model; coverage of
/// a scene with no observable surface); to_json() writes it as null.
struct Evaluation {
  double tolerance_m = 0.0;
  double coverage = 0.0;            ///< in [0, 1]
  double accuracy_mean_m = 0.0;     ///< mean distance of the model points to the true surface
  double accuracy_p95_m = 0.0;      ///< 95th percentile of those distances (nearest rank)
  double accuracy_max_m = 0.0;
  double precision = 0.0;           ///< fraction of model points within tolerance_m of it
  std::size_t model_points = 0;
  std::size_t surface_samples = 0;     ///< all samples of the true surfaces
  std::size_t observable_samples = 0;
  std::size_t covered_samples = 0;     ///< observable samples with a model point within tolerance
  double surface_area_m2 = 0.0;        ///< true area of the objects' surfaces
  double observable_area_m2 = 0.0;     ///< its observable part (estimated from the samples)
  /// Where the model is missing: observable and covered sample counts per object (index in
  /// Scene::objects) and per facing (the axis the true normal is closest to: +x, -x, +y, -y,
  /// +z, -z; -z is the underside).
  std::vector<std::size_t> object_observable, object_covered;
  std::array<std::size_t, 6> facing_observable{}, facing_covered{};
  /// Outliers: model points farther than tolerance_m from the true surface.
  std::size_t outliers = 0;
};

/// One JSON object with every field of Evaluation under the same names (NaN as null). This is
/// what `insitu evaluate` prints.
nlohmann::json to_json(const Evaluation& evaluation);

/// Scores models of one scene, many times: samples the true surfaces once at construction and
/// keeps a kd-tree whose memory is reused from one evaluate() to the next (report.json's
/// per-scan coverage). Not thread-safe (one instance per thread); runs its loops in parallel,
/// deterministically at any thread count.
class ModelEvaluator {
 public:
  /// `world` must be World(scene) and outlive the evaluator (it is not copied).
  /// @throws std::invalid_argument naming the key if `config` is not valid.
  /// @throws InputError for an unreadable mesh.
  ModelEvaluator(const Scene& scene, const World& world, const EvaluateConfig& config = {},
                 Parallelism parallelism = {});

  /// Scores `model_W` (points in the world frame; normals not used).
  Evaluation evaluate(const PointSet& model_W);

  const SurfaceSamples& samples() const { return samples_; }
  /// The observable samples the last evaluate() found uncovered: their points and true normals
  /// (3 x m each), in sample order.
  void uncovered(Eigen::Matrix3Xd* p_W, Eigen::Matrix3Xd* normal_W) const;
  const EvaluateConfig& config() const { return config_; }

 private:
  std::vector<std::uint8_t> covered_flag_;  // per observable sample, of the last evaluate()
  const World* world_;
  EvaluateConfig config_;
  Parallelism parallelism_;
  SurfaceSamples samples_;
  std::vector<std::uint32_t> observable_index_;  // indices of the observable samples
  KdTree tree_;
  std::vector<double> distances_m_;
};

/// One-off scoring: builds World(scene), samples with the default SurfaceSamplingConfig and
/// evaluates `model_W` at `tolerance_m`.
/// @throws InputError for an unreadable mesh or a bad shape (as World), std::invalid_argument
///         if tolerance_m is not positive.
Evaluation evaluate_model(const Scene& scene, const PointSet& model_W, double tolerance_m = 0.005);

/// Same with every setting explicit.
Evaluation evaluate_model(const Scene& scene, const PointSet& model_W, const EvaluateConfig& config,
                          Parallelism parallelism = {});

}  // namespace insitu
