#include "stages/view_config_stage.h"

#include <stdexcept>

#include "kernels/view_configs.h"
#include "schemas/voxel_grid.h"

namespace insitu {

bool ViewConfigStageConfig::is_valid(std::string* error) const {
  if (num_rolls < 1) {
    *error = "num_rolls must be >= 1";
    return false;
  }
  if (max_views < 1) {
    *error = "max_views must be >= 1";
    return false;
  }
  if (!(check.margin_m >= 0)) {
    *error = "check.margin_m must be >= 0";
    return false;
  }
  return true;
}

ViewConfigStage::ViewConfigStage(const RobotConfig& robot, const Pose& X_FS,
                                 ViewConfigStageConfig config, Parallelism parallelism)
    : robot_(robot), X_FS_(X_FS), config_(config), parallelism_(parallelism) {
  std::string error;
  if (!config_.is_valid(&error)) throw std::invalid_argument("ViewConfigStageConfig: " + error);
  const std::size_t per_view = static_cast<std::size_t>(config_.num_rolls) * 8;
  scratch_q_.resize(per_view);
  scratch_roll_.resize(per_view);
}

ViewConfigStage::~ViewConfigStage() = default;

void ViewConfigStage::run(BufferStore& buffers) {
  const auto& views = buffers.get(buffer::kViews).views;
  const auto& map = buffers.get(buffer::kMap);
  auto& out = buffers.get(buffer::kViewConfigs);
  if (!checker_ || checked_map_ != &map) {
    checker_ = std::make_unique<ArmMapChecker>(map, config_.check, parallelism_);
    checked_map_ = &map;
  } else {
    checker_->refresh(parallelism_);
  }

  out.configs.clear();
  out.views_examined = 0;
  // Candidates in batches, best first: IK, then the statuses of the batch in parallel into
  // their own slots, until enough candidates have a configuration not in collision.
  std::size_t useful = 0;
  std::size_t v = 0;
  while (v < views.size() && useful < config_.max_views &&
         out.configs.size() < config_.max_configs) {
    const std::size_t batch_begin = out.configs.size();
    std::size_t batch_views = 0;
    for (; v < views.size() && batch_views < kBatchViews; ++v) {
      ++out.views_examined;
      const std::size_t flat = views[v].flat_index;
      if (flat >= reachable_.size()) reachable_.resize(flat + 1, 0);
      if (reachable_[flat] == 2) continue;
      const std::size_t n = view_configurations(robot_, X_FS_, views[v].position_W,
                                                views[v].axis_W, config_.num_rolls,
                                                scratch_q_.size(), scratch_q_.data(),
                                                scratch_roll_.data());
      reachable_[flat] = n > 0 ? 1 : 2;
      if (n == 0) continue;
      ++batch_views;
      for (std::size_t i = 0; i < std::min(n, scratch_q_.size()); ++i) {
        ViewConfig c;
        c.view = static_cast<int>(v);
        c.roll = scratch_roll_[i];
        c.q_rad = scratch_q_[i];
        out.configs.push_back(c);
      }
    }
    const std::size_t batch_end = out.configs.size();
    parallel_for(batch_end - batch_begin, parallelism_, [&](std::size_t i) {
      ViewConfig& c = out.configs[batch_begin + i];
      c.check = checker_->check(robot_, X_FS_, c.q_rad);
    });
    int last_view = -1;
    for (std::size_t i = batch_begin; i < batch_end; ++i) {
      const ViewConfig& c = out.configs[i];
      if (c.check.status == ConfigStatus::kCollision || c.view == last_view) continue;
      last_view = c.view;
      ++useful;
    }
  }
}

}  // namespace insitu
