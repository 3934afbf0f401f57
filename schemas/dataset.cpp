#include "schemas/dataset.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iterator>
#include <stdexcept>

#include <nlohmann/json.hpp>

#include "schemas/atomic_file.h"
#include "schemas/embedded_schemas.h"
#include "schemas/error.h"
#include "schemas/json_schema.h"
#include "schemas/png_io.h"
#include "schemas/pose_json.h"

namespace insitu {
namespace {

using nlohmann::json;

std::string escape_pointer_token(const std::string& key) {
  std::string out;
  for (char c : key) {
    if (c == '~') out += "~0";
    else if (c == '/') out += "~1";
    else out += c;
  }
  return out;
}

// nlohmann rejects a number outside double range ("1e999") with an error that has a byte offset
// but no JSON path. This SAX pass only tracks where it is, so such a number is reported as
// "/scans/3/joint_deg/2"; every other syntax error is left to parse_json_text (line, column).
class NumberRangeCheck : public nlohmann::json_sax<json> {
 public:
  bool null() override { return value_done(); }
  bool boolean(bool) override { return value_done(); }
  bool number_integer(number_integer_t) override { return value_done(); }
  bool number_unsigned(number_unsigned_t) override { return value_done(); }
  bool number_float(number_float_t, const string_t&) override { return value_done(); }
  bool string(string_t&) override { return value_done(); }
  bool binary(binary_t&) override { return value_done(); }
  bool start_object(std::size_t) override { return push(false); }
  bool key(string_t& k) override {
    stack_.back().key = k;
    return true;
  }
  bool end_object() override { return pop(); }
  bool start_array(std::size_t) override { return push(true); }
  bool end_array() override { return pop(); }
  bool parse_error(std::size_t, const std::string& last_token,
                   const nlohmann::detail::exception& error) override {
    constexpr int kNumberOverflow = 406;
    if (error.id == kNumberOverflow) {
      overflow_ = true;
      token_ = last_token;
      for (const Frame& f : stack_) {
        path_ += '/';
        path_ += f.is_array ? std::to_string(f.index) : escape_pointer_token(f.key);
      }
    }
    return false;
  }

  bool overflow() const { return overflow_; }
  const std::string& path() const { return path_; }
  const std::string& token() const { return token_; }

 private:
  struct Frame {
    bool is_array = false;
    std::size_t index = 0;  // arrays: the element being read
    std::string key;        // objects: the member being read
  };
  bool value_done() {
    if (!stack_.empty() && stack_.back().is_array) ++stack_.back().index;
    return true;
  }
  bool push(bool is_array) {
    stack_.push_back(Frame{is_array, 0, {}});
    return true;
  }
  bool pop() {
    stack_.pop_back();
    return value_done();
  }
  std::vector<Frame> stack_;
  bool overflow_ = false;
  std::string path_;
  std::string token_;
};

int int_from_json(const json& j, const std::string& file, const std::string& json_path) {
  if (!j.is_number_integer()) throw InputError(file, json_path, "expected an integer");
  const auto v = j.get<std::int64_t>();
  if (v < 1 || v > 16384) throw InputError(file, json_path, "must be in [1, 16384]");
  return static_cast<int>(v);
}

ScannerConfig scanner_from_json(const json& j, const std::string& file) {
  ScannerConfig s;
  const std::string p = "/scanner";
  if (!j.is_object()) throw InputError(file, p, "expected an object");
  if (j.contains("width")) s.width = int_from_json(j["width"], file, p + "/width");
  if (j.contains("height")) s.height = int_from_json(j["height"], file, p + "/height");
  auto number = [&](const char* key, double* out, bool degrees) {
    if (!j.contains(key)) return;
    const double v = finite_number_from_json(j[key], file, p + "/" + key);
    *out = degrees ? deg_to_rad(v) : v;
  };
  number("fov_deg", &s.fov_rad, true);
  number("min_range_m", &s.min_range_m, false);
  number("max_range_m", &s.max_range_m, false);
  number("noise_sigma_m", &s.noise_sigma_m, false);
  number("breakdown_angle_deg", &s.breakdown_angle_rad, true);
  if (j.contains("mount")) s.X_FS = pose_from_json_rpy_deg(j["mount"], file, p + "/mount");
  if (!(s.min_range_m < s.max_range_m)) {
    throw InputError(file, p + "/max_range_m", "must be greater than min_range_m");
  }
  return s;
}

json scanner_to_json(const ScannerConfig& s) {
  return {{"width", s.width},
          {"height", s.height},
          {"fov_deg", rad_to_deg(s.fov_rad)},
          {"min_range_m", s.min_range_m},
          {"max_range_m", s.max_range_m},
          {"noise_sigma_m", s.noise_sigma_m},
          {"breakdown_angle_deg", rad_to_deg(s.breakdown_angle_rad)},
          {"mount", pose_to_json_rpy_deg(s.X_FS)}};
}

json scan_to_json(const DatasetScan& scan) {
  json joints = json::array();
  for (double q : scan.joint_rad) joints.push_back(rad_to_deg(q));
  json entry = {{"file", scan.file}, {"scanner_pose", pose_to_json_quat_wxyz(scan.X_WS)}, {"joint_deg", joints}};
  if (!scan.origin.kind.empty()) entry["kind"] = scan.origin.kind;
  if (scan.origin.view_flat_index) entry["view_flat_index"] = *scan.origin.view_flat_index;
  if (scan.origin.path_length_rad) entry["path_length_rad"] = *scan.origin.path_length_rad;
  if (scan.origin.motion_s) entry["motion_s"] = *scan.origin.motion_s;
  if (scan.origin.scan_s) entry["scan_s"] = *scan.origin.scan_s;
  if (scan.placement)
    entry["base_placement"] = {{"station", scan.placement->station},
                               {"base", pose_to_json_quat_wxyz(scan.placement->X_WB)},
                               {"error_m", scan.placement->error_m},
                               {"error_deg", rad_to_deg(scan.placement->error_rad)}};
  return entry;
}

// The file's own layout: the header members one a line, then one line per scan, so a dataset of
// a thousand scans stays readable and diffable.
std::string format_dataset_json(const Dataset& dataset) {
  const json doc = dataset_to_json(dataset);
  std::string text = "{\n";
  for (const char* key : {"scanner", "workspace", "object_bbox", "range_scale_m", "pose_sigma"}) {
    if (doc.contains(key)) text += "  \"" + std::string(key) + "\": " + doc[key].dump() + ",\n";
  }
  text += "  \"scans\": [";
  const json& scans = doc["scans"];
  for (std::size_t i = 0; i < scans.size(); ++i) {
    text += (i == 0 ? "\n    " : ",\n    ") + scans[i].dump();
  }
  text += scans.empty() ? "]\n}\n" : "\n  ]\n}\n";
  return text;
}

void check_range_scale(double range_scale_m) {
  if (!(std::isfinite(range_scale_m) && range_scale_m > 0.0)) {
    throw std::invalid_argument("range_scale_m must be a finite positive number");
  }
}

// A scan's file must resolve inside the dataset folder by its text alone.
std::filesystem::path checked_scan_file(const json& j, const std::filesystem::path& dir,
                                        const std::string& file, const std::string& json_path) {
  if (!j.is_string() || j.get<std::string>().empty()) {
    throw InputError(file, json_path, "expected a non-empty string");
  }
  const std::string text = j.get<std::string>();
  const std::filesystem::path relative(text);
  if (relative.is_absolute() || relative.has_root_name() || relative.has_root_directory()) {
    throw InputError(file, json_path, "\"" + text + "\" must be a path relative to the dataset folder");
  }
  const std::filesystem::path normal = relative.lexically_normal();
  if (normal.empty() || *normal.begin() == ".." || normal == ".") {
    throw InputError(file, json_path, "\"" + text + "\" leaves the dataset folder");
  }
  const std::filesystem::path full = dir / normal;
  std::error_code ec;
  if (!std::filesystem::is_regular_file(full, ec)) {
    throw InputError(file, json_path, "no such file " + text + " (looked for " + full.string() + ")");
  }
  return full;
}

// The schema has checked the document already; these keep the reading safe on its own.
const json& member(const json& j, const char* key, const std::string& file, const std::string& json_path) {
  if (!j.is_object()) throw InputError(file, json_path, "expected an object");
  const auto it = j.find(key);
  if (it == j.end()) throw InputError(file, json_path, std::string("missing key \"") + key + "\"");
  return *it;
}

const json& array_member(const json& j, const char* key, std::size_t size, const std::string& file,
                         const std::string& json_path) {
  const json& a = member(j, key, file, json_path);
  if (!a.is_array() || (size > 0 && a.size() != size)) {
    throw InputError(file, json_path + "/" + key,
                     size > 0 ? "expected an array of " + std::to_string(size) + " numbers" : "expected an array");
  }
  return a;
}

}  // namespace

Dataset dataset_from_json(const json& doc, const std::filesystem::path& dir, const std::string& file) {
  validate_json(doc, embedded::kSchema_dataset, file);

  Dataset d;
  d.dir = dir;
  d.scanner = scanner_from_json(member(doc, "scanner", file, ""), file);

  const json& ws = member(doc, "workspace", file, "");
  d.workspace.box = aabb_from_json(json{{"min", member(ws, "min", file, "/workspace")},
                                        {"max", member(ws, "max", file, "/workspace")}},
                                   file, "/workspace");
  if (ws.contains("resolution_m")) {
    d.workspace.resolution_m = finite_number_from_json(ws["resolution_m"], file, "/workspace/resolution_m");
  }
  d.object_bbox = aabb_from_json(member(doc, "object_bbox", file, ""), file, "/object_bbox");
  if (!d.workspace.box.contains(d.object_bbox)) {
    throw InputError(file, "/object_bbox", "must lie inside the workspace");
  }
  if (doc.contains("range_scale_m")) {
    d.range_scale_m = finite_number_from_json(doc["range_scale_m"], file, "/range_scale_m");
  }

  if (doc.contains("pose_sigma")) {
    const json& ps = doc["pose_sigma"];
    PoseSigma sigma;
    sigma.rotation_rad = deg_to_rad(
        finite_number_from_json(member(ps, "rotation_deg", file, "/pose_sigma"), file, "/pose_sigma/rotation_deg"));
    sigma.translation_m = finite_number_from_json(member(ps, "translation_m", file, "/pose_sigma"), file,
                                                  "/pose_sigma/translation_m");
    d.pose_sigma = sigma;
  }

  const json& scans = array_member(doc, "scans", 0, file, "");
  d.scans.reserve(scans.size());
  for (std::size_t i = 0; i < scans.size(); ++i) {
    const std::string p = "/scans/" + std::to_string(i);
    const json& s = scans[i];
    DatasetScan scan;
    checked_scan_file(member(s, "file", file, p), dir, file, p + "/file");
    scan.file = s["file"].get<std::string>();
    scan.X_WS = pose_from_json_quat_wxyz(member(s, "scanner_pose", file, p), file, p + "/scanner_pose");
    const json& joints = array_member(s, "joint_deg", scan.joint_rad.size(), file, p);
    for (std::size_t k = 0; k < scan.joint_rad.size(); ++k) {
      scan.joint_rad[k] = deg_to_rad(finite_number_from_json(joints[k], file, p + "/joint_deg/" + std::to_string(k)));
    }
    // The schema has checked the optional fields' types, the enum and the ranges.
    if (s.contains("kind")) scan.origin.kind = s["kind"].get<std::string>();
    if (s.contains("view_flat_index")) {
      if (!s["view_flat_index"].is_number_unsigned())
        throw InputError(file, p + "/view_flat_index", "expected a non-negative integer");
      scan.origin.view_flat_index = s["view_flat_index"].get<std::uint64_t>();
    }
    if (s.contains("path_length_rad"))
      scan.origin.path_length_rad = finite_number_from_json(s["path_length_rad"], file, p + "/path_length_rad");
    if (s.contains("motion_s"))
      scan.origin.motion_s = finite_number_from_json(s["motion_s"], file, p + "/motion_s");
    if (s.contains("scan_s"))
      scan.origin.scan_s = finite_number_from_json(s["scan_s"], file, p + "/scan_s");
    if (s.contains("base_placement")) {
      const json& b = s["base_placement"];
      const std::string q = p + "/base_placement";
      BasePlacement placed;
      placed.station = b["station"].get<int>();
      placed.X_WB = pose_from_json_quat_wxyz(b["base"], file, q + "/base");
      placed.error_m = finite_number_from_json(b["error_m"], file, q + "/error_m");
      placed.error_rad = deg_to_rad(finite_number_from_json(b["error_deg"], file, q + "/error_deg"));
      scan.placement = placed;
    }
    d.scans.push_back(std::move(scan));
  }
  return d;
}

Dataset read_dataset(const std::filesystem::path& dir) {
  const std::filesystem::path path = dir / "dataset.json";
  const std::string file = path.string();
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) {
    throw InputError(file, "", std::filesystem::is_directory(dir, ec)
                                   ? "cannot open: no such file (is this a dataset folder?)"
                                   : "cannot open: the dataset folder does not exist");
  }
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(file, "", "cannot open");
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (in.bad()) throw InputError(file, "", "read error");

  NumberRangeCheck range_check;
  json::sax_parse(text, &range_check);
  if (range_check.overflow()) {
    throw InputError(file, range_check.path(),
                     "number " + range_check.token() + " is outside the range of a double (not finite)");
  }
  return dataset_from_json(parse_json_text(text, file), dir, file);
}

json dataset_to_json(const Dataset& dataset) {
  json scans = json::array();
  for (const DatasetScan& scan : dataset.scans) scans.push_back(scan_to_json(scan));
  json doc = {{"scanner", scanner_to_json(dataset.scanner)},
              {"workspace",
               {{"min", vector3_to_json(dataset.workspace.box.min)},
                {"max", vector3_to_json(dataset.workspace.box.max)},
                {"resolution_m", dataset.workspace.resolution_m}}},
              {"object_bbox", aabb_to_json(dataset.object_bbox)},
              {"range_scale_m", dataset.range_scale_m}};
  if (dataset.pose_sigma)
    doc["pose_sigma"] = {{"rotation_deg", rad_to_deg(dataset.pose_sigma->rotation_rad)},
                         {"translation_m", dataset.pose_sigma->translation_m}};
  doc["scans"] = scans;
  return doc;
}

RangeImage read_range_image(const std::filesystem::path& png, const Dataset& dataset) {
  const Gray16Image samples = read_png_gray16(png, dataset.scanner.width, dataset.scanner.height);
  RangeImage image(samples.width, samples.height);
  for (std::size_t i = 0; i < samples.value.size(); ++i) {
    const std::uint16_t s = samples.value[i];
    image.range_m[i] = s == kNoReturnSample      ? RangeImage::kNoReturn
                       : s == kBeyondRangeSample ? RangeImage::kBeyondRange
                                                 : static_cast<float>(s * dataset.range_scale_m);
  }
  return image;
}

Scan read_scan(const Dataset& dataset, std::size_t i) {
  if (i >= dataset.scans.size()) throw std::out_of_range("read_scan: no scan " + std::to_string(i));
  const DatasetScan& entry = dataset.scans[i];
  Scan scan;
  scan.index = static_cast<int>(i);
  scan.image = read_range_image(dataset.dir / entry.file, dataset);
  scan.X_WS = entry.X_WS;
  scan.joint_rad = entry.joint_rad;
  scan.placement = entry.placement;
  return scan;
}

std::uint16_t range_to_sample(float range_m, double range_scale_m) {
  if (range_m == RangeImage::kBeyondRange) return kBeyondRangeSample;
  if (!RangeImage::is_hit(range_m)) return kNoReturnSample;  // 0, NaN, negative, -inf
  const double units = std::round(static_cast<double>(range_m) / range_scale_m);
  return static_cast<std::uint16_t>(std::clamp(units, 1.0, static_cast<double>(kMaxHitSample)));
}

void write_range_image(const std::filesystem::path& png, const RangeImage& image, double range_scale_m) {
  check_range_scale(range_scale_m);
  if (image.width <= 0 || image.height <= 0 ||
      image.range_m.size() != static_cast<std::size_t>(image.width) * image.height) {
    throw std::invalid_argument("write_range_image: image is empty or range_m.size() != width * height");
  }
  Gray16Image samples(image.width, image.height);
  for (std::size_t i = 0; i < image.range_m.size(); ++i) {
    samples.value[i] = range_to_sample(image.range_m[i], range_scale_m);
  }
  write_png_gray16(png, samples);
}

DatasetWriter::DatasetWriter(std::filesystem::path dir, const ScannerConfig& scanner,
                             const WorkspaceConfig& workspace, const Aabb& object_bbox,
                             double range_scale_m) {
  check_range_scale(range_scale_m);
  dataset_.scanner = scanner;
  dataset_.workspace = workspace;
  dataset_.object_bbox = object_bbox;
  dataset_.range_scale_m = range_scale_m;
  dataset_.dir = std::move(dir);
  std::filesystem::create_directories(dataset_.dir / "scans");
  write_json();
}

void DatasetWriter::set_pose_sigma(const PoseSigma& sigma) {
  if (!(sigma.rotation_rad > 0 && sigma.translation_m > 0 && std::isfinite(sigma.rotation_rad) &&
        std::isfinite(sigma.translation_m)))
    throw std::invalid_argument("DatasetWriter::set_pose_sigma: sigmas must be finite and positive");
  dataset_.pose_sigma = sigma;
  write_json();
}

DatasetWriter::DatasetWriter(Dataset existing) : dataset_(std::move(existing)) {
  check_range_scale(dataset_.range_scale_m);
}

void DatasetWriter::add(const Scan& scan, const ScanOrigin& origin) {
  if (scan.image.width != dataset_.scanner.width || scan.image.height != dataset_.scanner.height) {
    throw std::invalid_argument("DatasetWriter::add: image is " + std::to_string(scan.image.width) + "x" +
                                std::to_string(scan.image.height) + ", the scanner is " +
                                std::to_string(dataset_.scanner.width) + "x" +
                                std::to_string(dataset_.scanner.height));
  }
  char name[32];
  std::snprintf(name, sizeof name, "scans/%04zu.png", dataset_.scans.size());
  write_range_image(dataset_.dir / name, scan.image, dataset_.range_scale_m);
  dataset_.scans.push_back(
      DatasetScan{name, scan.X_WS, scan.joint_rad, origin, scan.placement});
  try {
    write_json();
  } catch (...) {
    dataset_.scans.pop_back();  // keep the in-memory list equal to the file on disk
    throw;
  }
}

void DatasetWriter::write_json() const {
  write_file_atomically(dataset_.dir / "dataset.json", format_dataset_json(dataset_));
}

Scan as_recorded(const Scan& scan, double range_scale_m) {
  Scan recorded;
  recorded.index = scan.index;
  recorded.image = scan.image;
  for (float& r : recorded.image.range_m) {
    const std::uint16_t s = range_to_sample(r, range_scale_m);
    r = s == kNoReturnSample      ? RangeImage::kNoReturn
        : s == kBeyondRangeSample ? RangeImage::kBeyondRange
                                  : static_cast<float>(s * range_scale_m);
  }
  const nlohmann::json pose = pose_to_json_quat_wxyz(scan.X_WS);
  recorded.X_WS = pose_from_json_quat_wxyz(pose, "", "");
  for (int j = 0; j < 6; ++j) {
    const nlohmann::json deg = rad_to_deg(scan.joint_rad[j]);
    recorded.joint_rad[j] = deg_to_rad(deg.get<double>());
  }
  if (scan.placement) {
    BasePlacement placed = *scan.placement;
    placed.X_WB = pose_from_json_quat_wxyz(pose_to_json_quat_wxyz(placed.X_WB), "", "");
    placed.error_rad = deg_to_rad(nlohmann::json(rad_to_deg(placed.error_rad)).get<double>());
    recorded.placement = placed;
  }
  return recorded;
}

}  // namespace insitu
