#pragma once
/// @file
/// The dataset directory of contract §5, read and written:
///
///     DIR/dataset.json       scanner, workspace, object_bbox, range_scale_m, scans[]
///     DIR/scans/0000.png     16-bit greyscale range images, one per scan
///
/// A PNG sample s stands for: s == 0 no return, s == 65535 beyond range (free up to
/// max_range_m), otherwise the range s * range_scale_m metres along the pixel's ray
/// (pixel_ray_S() of range_image.h). The JSON Schema is schemas/dataset.schema.json.

#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json_fwd.hpp>

#include "schemas/pose.h"
#include "schemas/pose_sigma.h"
#include "schemas/range_image.h"
#include "schemas/robot_config.h"
#include "schemas/scan.h"
#include "schemas/scanner_config.h"
#include "schemas/scene.h"

namespace insitu {

/// PNG sample values with a meaning of their own; hits are stored as 1 .. kMaxHitSample.
constexpr std::uint16_t kNoReturnSample = 0;
constexpr std::uint16_t kBeyondRangeSample = 65535;
constexpr std::uint16_t kMaxHitSample = 65534;

/// Why and how a scan was taken: the optional fields of a dataset.json scan entry that `scan`
/// writes so that `scan --resume` can restore its planner (contract §5 lists the required ones;
/// older datasets have none of these, and `process` needs none).
struct ScanOrigin {
  std::string kind;                              ///< "initial", "modeling", "exploration"; "" unknown
  std::optional<std::uint64_t> view_flat_index;  ///< modeling scans: the planned viewpoint (ViewSpace flat index)
  std::optional<double> path_length_rad;         ///< joint-space length of the path to the scan, radians
  std::optional<double> motion_s;                ///< how long the motion to the scan took, seconds
  std::optional<double> scan_s;                  ///< how long the scan took, seconds
};

/// One entry of dataset.json "scans".
struct DatasetScan {
  std::string file;                ///< as written in dataset.json, relative to the dataset folder
  Pose X_WS = Pose::Identity();    ///< scanner pose in the world as the robot reported it
  JointVector joint_rad{};         ///< joint angles as the robot reported them, radians
  ScanOrigin origin;               ///< optional provenance (empty when the file has none)
  std::optional<BasePlacement> placement;  ///< "base_placement": a new station's first scan
};

struct Dataset {
  ScannerConfig scanner;
  WorkspaceConfig workspace;
  Aabb object_bbox;
  double range_scale_m = 0.0001;   ///< metres per PNG sample unit
  std::vector<DatasetScan> scans;  ///< in recording order; scans[i] is scan index i
  /// "pose_sigma" {"rotation_deg", "translation_m"}, optional: where the recorder knew its robot.
  std::optional<PoseSigma> pose_sigma;
  std::filesystem::path dir;       ///< the folder read_dataset() read (not stored in the file)
};

/// Reads and validates DIR/dataset.json: JSON syntax; numbers in double range (1e999 is an
/// error, with the JSON path of the number); the JSON Schema (unknown keys, types, ranges); then
/// min < max for both boxes and object_bbox inside the workspace; min_range_m < max_range_m;
/// each scan's quaternion within kQuaternionNormTolerance of unit norm; each scan "file" a
/// relative path that stays inside DIR lexically (no absolute path, no escaping ".."; symbolic
/// links are the user's own business) and names an existing regular file. The PNGs' contents are
/// checked when they are read (read_range_image).
/// @throws InputError(DIR/dataset.json, json_pointer, message), e.g.
///         "d/dataset.json: /scans/3/file: no such file scans/0003.png".
Dataset read_dataset(const std::filesystem::path& dir);

/// The same checks on a parsed document (without the syntax and number-range ones); `dir` is
/// where scan files are looked up, `file` the name used in messages.
Dataset dataset_from_json(const nlohmann::json& doc, const std::filesystem::path& dir,
                          const std::string& file);

/// The dataset.json document of `dataset` (dataset.dir is not written). Doubles are written
/// with round-trip precision; the scanner mount as {"xyz", "rpy_deg"}.
nlohmann::json dataset_to_json(const Dataset& dataset);

/// Reads a range image of `dataset`: the PNG must be 16-bit greyscale of exactly
/// scanner.width x scanner.height pixels. Sample 0 -> RangeImage::kNoReturn,
/// 65535 -> RangeImage::kBeyondRange, s -> s * range_scale_m metres.
/// @throws InputError(png, field, message) as read_png_gray16 ("size" for a wrong size).
RangeImage read_range_image(const std::filesystem::path& png, const Dataset& dataset);

/// Scan i of a dataset read by read_dataset(): its image (from dataset.dir / scans[i].file),
/// reported pose and joints, index = i. @throws InputError as read_range_image;
/// std::out_of_range if i >= scans.size().
Scan read_scan(const Dataset& dataset, std::size_t i);

/// The PNG sample for a range: a hit (finite r > 0) is r / range_scale_m rounded to the nearest
/// integer and clamped to [1, kMaxHitSample] — so a hit nearer than range_scale_m/2 is stored as
/// 1, and one farther than 65534 * range_scale_m (6.5534 m at the default scale) as 65534;
/// kBeyondRange (+inf) -> 65535; kNoReturn, NaN, negative values and -inf -> 0 (no return).
std::uint16_t range_to_sample(float range_m, double range_scale_m);

/// Writes `image` as a 16-bit greyscale PNG with range_to_sample(), atomically (the file is
/// either unchanged or complete). @throws std::invalid_argument if range_scale_m is not a finite
/// positive number or the image is empty or inconsistent; std::runtime_error on I/O failure.
void write_range_image(const std::filesystem::path& png, const RangeImage& image,
                       double range_scale_m);

/// `scan` exactly as read_scan() will read it back after DatasetWriter::add(): ranges quantised
/// to the PNG samples, the pose through its stored quaternion, joint angles through degrees.
/// The live loop perceives this, so re-playing its dataset with `process` gives the same model.
Scan as_recorded(const Scan& scan, double range_scale_m);

/// Records a dataset as scans arrive, so that after a kill at any instant DIR is a valid
/// dataset holding every scan whose add() returned.
///
/// The constructor creates DIR and DIR/scans and writes dataset.json with no scans. add() writes
/// scans/NNNN.png (NNNN = the number of scans added before, at least 4 digits), then rewrites
/// dataset.json, each file atomically (write_file_atomically). A kill between the two leaves an
/// unlisted PNG, which readers ignore. An existing dataset in DIR is replaced: its dataset.json
/// at once, its PNGs as they are overwritten (PNGs not listed in dataset.json are ignored).
class DatasetWriter {
 public:
  /// @throws std::invalid_argument if range_scale_m is not finite and positive;
  ///         std::runtime_error (std::filesystem::filesystem_error) if DIR cannot be written.
  DatasetWriter(std::filesystem::path dir, const ScannerConfig& scanner,
                const WorkspaceConfig& workspace, const Aabb& object_bbox,
                double range_scale_m = Dataset{}.range_scale_m);

  /// Continues `existing` (as read_dataset() returned it, `existing.dir` its folder): writes
  /// nothing until the next add(), which appends scan existing.scans.size(). PNGs beyond the
  /// listed ones (left by a kill between a PNG and its dataset.json) are overwritten as scans
  /// arrive. @throws std::invalid_argument if range_scale_m is not finite and positive.
  explicit DatasetWriter(Dataset existing);

  /// Appends one scan (scan.index is not stored: the position is the index) with its optional
  /// provenance. @throws std::invalid_argument if the image size differs from scanner.width x
  /// height; std::runtime_error on I/O failure (the dataset on disk stays valid).
  void add(const Scan& scan, const ScanOrigin& origin = {});
  /// Records the robot's pose uncertainty in dataset.json (rewritten atomically now).
  /// @throws std::invalid_argument unless both sigmas are finite and positive.
  void set_pose_sigma(const PoseSigma& sigma);

  const Dataset& dataset() const { return dataset_; }
  const std::filesystem::path& dir() const { return dataset_.dir; }

 private:
  void write_json() const;
  Dataset dataset_;
};

}  // namespace insitu
