#include "pipeline/sim/evaluate.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace insitu {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

nlohmann::json number_or_null(double x) { return std::isfinite(x) ? nlohmann::json(x) : nlohmann::json(nullptr); }

}  // namespace

bool EvaluateConfig::is_valid(std::string* error) const {
  if (!(tolerance_m > 0.0 && std::isfinite(tolerance_m))) {
    if (error != nullptr) *error = "tolerance_m: must be > 0";
    return false;
  }
  return sampling.is_valid(error);
}

namespace {

nlohmann::json share(std::size_t observable, std::size_t covered) {
  return {{"observable_samples", observable},
          {"covered_samples", covered},
          {"coverage", observable ? number_or_null(static_cast<double>(covered) / observable)
                                  : nlohmann::json(nullptr)}};
}

nlohmann::json per_object(const Evaluation& e) {
  nlohmann::json out = nlohmann::json::array();
  for (std::size_t i = 0; i < e.object_observable.size(); ++i) {
    nlohmann::json o = share(e.object_observable[i], e.object_covered[i]);
    o["object"] = i;
    out.push_back(o);
  }
  return out;
}

nlohmann::json per_facing(const Evaluation& e) {
  static const char* const kNames[6] = {"+x", "-x", "+y", "-y", "+z", "-z"};
  nlohmann::json out = nlohmann::json::object();
  for (int f = 0; f < 6; ++f) out[kNames[f]] = share(e.facing_observable[f], e.facing_covered[f]);
  return out;
}

}  // namespace

nlohmann::json to_json(const Evaluation& e) {
  return {{"coverage", number_or_null(e.coverage)},
          {"accuracy_mean_m", number_or_null(e.accuracy_mean_m)},
          {"accuracy_p95_m", number_or_null(e.accuracy_p95_m)},
          {"accuracy_max_m", number_or_null(e.accuracy_max_m)},
          {"precision", number_or_null(e.precision)},
          {"tolerance_m", e.tolerance_m},
          {"model_points", e.model_points},
          {"surface_samples", e.surface_samples},
          {"observable_samples", e.observable_samples},
          {"covered_samples", e.covered_samples},
          {"surface_area_m2", e.surface_area_m2},
          {"observable_area_m2", e.observable_area_m2},
          {"outliers", e.outliers},
          {"per_object", per_object(e)},
          {"per_facing", per_facing(e)}};
}

ModelEvaluator::ModelEvaluator(const Scene& scene, const World& world, const EvaluateConfig& config,
                               Parallelism parallelism)
    : world_(&world), config_(config), parallelism_(parallelism) {
  std::string error;
  if (!config_.is_valid(&error)) throw std::invalid_argument("EvaluateConfig: " + error);
  samples_ = sample_object_surfaces(scene, world, config_.sampling, parallelism_);
  for (std::size_t i = 0; i < samples_.size(); ++i)
    if (samples_.observable[i]) observable_index_.push_back(static_cast<std::uint32_t>(i));
}

void ModelEvaluator::uncovered(Eigen::Matrix3Xd* p_W, Eigen::Matrix3Xd* normal_W) const {
  std::size_t m = 0;
  for (const std::uint8_t c : covered_flag_) m += c ? 0 : 1;
  p_W->resize(3, static_cast<Eigen::Index>(m));
  normal_W->resize(3, static_cast<Eigen::Index>(m));
  std::size_t j = 0;
  for (std::size_t k = 0; k < covered_flag_.size(); ++k) {
    if (covered_flag_[k]) continue;
    p_W->col(static_cast<Eigen::Index>(j)) = samples_.p_W.col(observable_index_[k]);
    normal_W->col(static_cast<Eigen::Index>(j)) = samples_.normal_W.col(observable_index_[k]);
    ++j;
  }
}

Evaluation ModelEvaluator::evaluate(const PointSet& model_W) {
  Evaluation e;
  e.tolerance_m = config_.tolerance_m;
  e.model_points = model_W.size();
  e.surface_samples = samples_.size();
  e.observable_samples = observable_index_.size();
  e.surface_area_m2 = samples_.area_m2;
  e.observable_area_m2 = samples_.observable_area_m2();
  const std::size_t n = model_W.size();
  covered_flag_.assign(observable_index_.size(), 0);

  // Coverage: observable samples with a model point within the tolerance.
  if (observable_index_.empty()) {
    e.coverage = kNaN;
  } else if (n > 0) {
    tree_.build(n, model_W.xyz().data());
    const auto tolerance = static_cast<float>(config_.tolerance_m);
    const std::size_t tasks = static_cast<std::size_t>(std::max(1, parallelism_.threads));
    std::vector<std::size_t> covered(tasks, 0);
    parallel_chunks(observable_index_.size(), tasks, parallelism_, [&](std::size_t t, std::size_t begin, std::size_t end) {
      std::size_t count = 0;
      for (std::size_t k = begin; k < end; ++k) {
        const Eigen::Vector3f q = samples_.p_W.col(observable_index_[k]).cast<float>();
        std::uint32_t index;
        float d2;
        if (tree_.nearest(q.data(), tolerance, &index, &d2)) {
          ++count;
          covered_flag_[k] = 1;
        }
      }
      covered[t] = count;
    });
    for (std::size_t c : covered) e.covered_samples += c;
    e.coverage = static_cast<double>(e.covered_samples) / static_cast<double>(observable_index_.size());
  }
  // Where the covered and missing samples are, by object and by facing.
  std::size_t objects = 0;
  for (int o : samples_.object_index) objects = std::max(objects, static_cast<std::size_t>(o) + 1);
  e.object_observable.assign(objects, 0);
  e.object_covered.assign(objects, 0);
  for (std::size_t k = 0; k < observable_index_.size(); ++k) {
    const std::uint32_t i = observable_index_[k];
    const auto object = static_cast<std::size_t>(samples_.object_index[i]);
    Eigen::Index axis;
    const Eigen::Vector3d normal = samples_.normal_W.col(i);
    normal.cwiseAbs().maxCoeff(&axis);
    const int facing = 2 * static_cast<int>(axis) + (normal[axis] < 0 ? 1 : 0);
    ++e.object_observable[object];
    ++e.facing_observable[static_cast<std::size_t>(facing)];
    e.object_covered[object] += covered_flag_[k];
    e.facing_covered[static_cast<std::size_t>(facing)] += covered_flag_[k];
  }

  // Accuracy: exact distance of every model point to the true object surfaces.
  if (n == 0) {
    e.accuracy_mean_m = e.accuracy_p95_m = e.accuracy_max_m = e.precision = kNaN;
    return e;
  }
  distances_m_.resize(n);
  parallel_for(n, parallelism_, [&](std::size_t i) {
    const Eigen::Vector3d p = model_W.xyz().col(static_cast<Eigen::Index>(i)).cast<double>();
    distances_m_[i] = world_->distance_to_surface_m(p, ShapeSet::kObject);
  });
  double sum = 0.0;
  std::size_t within = 0;
  for (double d : distances_m_) {  // serial, in index order: the same sum at any thread count
    sum += d;
    within += d <= config_.tolerance_m ? 1 : 0;
  }
  e.accuracy_mean_m = sum / static_cast<double>(n);
  e.precision = static_cast<double>(within) / static_cast<double>(n);
  e.outliers = n - within;
  // Nearest rank: the smallest distance with at least 95 % of the points at or below it.
  const std::size_t rank = static_cast<std::size_t>(std::ceil(0.95 * static_cast<double>(n))) - 1;
  std::nth_element(distances_m_.begin(), distances_m_.begin() + static_cast<std::ptrdiff_t>(rank), distances_m_.end());
  e.accuracy_p95_m = distances_m_[rank];
  e.accuracy_max_m = *std::max_element(distances_m_.begin() + static_cast<std::ptrdiff_t>(rank), distances_m_.end());
  return e;
}

Evaluation evaluate_model(const Scene& scene, const PointSet& model_W, double tolerance_m) {
  EvaluateConfig config;
  config.tolerance_m = tolerance_m;
  return evaluate_model(scene, model_W, config);
}

Evaluation evaluate_model(const Scene& scene, const PointSet& model_W, const EvaluateConfig& config,
                          Parallelism parallelism) {
  std::string error;
  if (!config.is_valid(&error)) throw std::invalid_argument("EvaluateConfig: " + error);
  const World world(scene);
  ModelEvaluator evaluator(scene, world, config, parallelism);
  return evaluator.evaluate(model_W);
}

}  // namespace insitu
