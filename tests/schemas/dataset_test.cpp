// The dataset format of contract §5: 16-bit PNG range images and dataset.json.
//
// Independent truth: a minimal PNG encoder written here from the PNG specification (stored,
// uncompressed deflate blocks, CRC-32, Adler-32) builds files byte by byte, so the decoder is
// checked against bytes whose meaning the test fixes (big-endian samples, row-major from the
// top-left); the encoder is then checked through that verified decoder. Expected samples are
// computed here from the contract's rule (round(r / scale)), not by the code under test.

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <random>
#include <regex>
#include <string>
#include <vector>

#include <unistd.h>

#include <nlohmann/json.hpp>

#include "schemas/dataset.h"
#include "schemas/embedded_schemas.h"
#include "schemas/error.h"
#include "schemas/png_io.h"
#include "schemas/pose_json.h"

namespace insitu {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

// Expects `statement` to throw InputError whose what() matches `pattern` (std::regex_search).
#define EXPECT_INPUT_ERROR(statement, pattern)                                             \
  do {                                                                                    \
    try {                                                                                 \
      statement;                                                                          \
      ADD_FAILURE() << "no InputError from " #statement;                                  \
    } catch (const InputError& e) {                                                       \
      EXPECT_TRUE(std::regex_search(e.what(), std::regex(pattern)))                       \
          << "message \"" << e.what() << "\" does not match /" << pattern << "/";         \
    }                                                                                     \
  } while (false)

// --- A PNG encoder from the specification (ISO/IEC 15948), for test input only. ------------

std::uint32_t crc32(const std::uint8_t* data, std::size_t n, std::uint32_t crc = 0xffffffffu) {
  for (std::size_t i = 0; i < n; ++i) {
    crc ^= data[i];
    for (int k = 0; k < 8; ++k) crc = (crc >> 1) ^ (0xedb88320u & (0u - (crc & 1u)));
  }
  return crc;
}

void put_be32(std::vector<std::uint8_t>* out, std::uint32_t v) {
  for (int shift = 24; shift >= 0; shift -= 8) out->push_back(static_cast<std::uint8_t>(v >> shift));
}

void put_chunk(std::vector<std::uint8_t>* out, const char type[4], const std::vector<std::uint8_t>& data) {
  put_be32(out, static_cast<std::uint32_t>(data.size()));
  std::vector<std::uint8_t> typed(type, type + 4);
  typed.insert(typed.end(), data.begin(), data.end());
  out->insert(out->end(), typed.begin(), typed.end());
  put_be32(out, crc32(typed.data(), typed.size()) ^ 0xffffffffu);
}

// A zlib stream of stored (uncompressed) deflate blocks.
std::vector<std::uint8_t> zlib_stored(const std::vector<std::uint8_t>& data) {
  std::vector<std::uint8_t> z = {0x78, 0x01};  // deflate, 32K window; (0x78 * 256 + 0x01) % 31 == 0
  std::size_t offset = 0;
  do {
    const std::size_t len = std::min<std::size_t>(65535, data.size() - offset);
    const bool last = offset + len == data.size();
    z.push_back(last ? 1 : 0);  // BFINAL, BTYPE = 00 (stored)
    z.push_back(static_cast<std::uint8_t>(len & 0xff));
    z.push_back(static_cast<std::uint8_t>(len >> 8));
    z.push_back(static_cast<std::uint8_t>(~len & 0xff));
    z.push_back(static_cast<std::uint8_t>((~len >> 8) & 0xff));
    z.insert(z.end(), data.begin() + offset, data.begin() + offset + len);
    offset += len;
  } while (offset < data.size());
  std::uint32_t a = 1, b = 0;  // Adler-32
  for (std::uint8_t byte : data) {
    a = (a + byte) % 65521;
    b = (b + a) % 65521;
  }
  put_be32(&z, (b << 16) | a);
  return z;
}

// `rows`: height rows of raw sample bytes as the PNG stores them (no filter byte).
std::vector<std::uint8_t> hand_png(int width, int bit_depth, int color_type,
                                   const std::vector<std::vector<std::uint8_t>>& rows) {
  std::vector<std::uint8_t> out = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  std::vector<std::uint8_t> ihdr;
  put_be32(&ihdr, static_cast<std::uint32_t>(width));
  put_be32(&ihdr, static_cast<std::uint32_t>(rows.size()));
  ihdr.insert(ihdr.end(), {static_cast<std::uint8_t>(bit_depth), static_cast<std::uint8_t>(color_type), 0, 0, 0});
  put_chunk(&out, "IHDR", ihdr);
  std::vector<std::uint8_t> scanlines;
  for (const auto& row : rows) {
    scanlines.push_back(0);  // filter type None
    scanlines.insert(scanlines.end(), row.begin(), row.end());
  }
  put_chunk(&out, "IDAT", zlib_stored(scanlines));
  put_chunk(&out, "IEND", {});
  return out;
}

// --- Files ---------------------------------------------------------------------------------

class TempDir {
 public:
  TempDir() {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    path_ = fs::path(::testing::TempDir()) /
            ("insitu_dataset_test_" + std::string(info->test_suite_name()) + "_" + info->name() +
             "_" + std::to_string(::getpid()));
    fs::remove_all(path_);
    fs::create_directories(path_);
  }
  ~TempDir() {
    std::error_code ignored;
    fs::remove_all(path_, ignored);
  }
  const fs::path& path() const { return path_; }

 private:
  fs::path path_;
};

void write_bytes(const fs::path& file, const std::vector<std::uint8_t>& bytes) {
  std::ofstream out(file, std::ios::binary | std::ios::trunc);
  out.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
}

std::vector<std::uint8_t> read_bytes(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

std::string read_text(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

void write_text(const fs::path& file, const std::string& text) {
  std::ofstream out(file, std::ios::binary | std::ios::trunc);
  out << text;
}

std::vector<std::uint8_t> be16_row(const std::vector<std::uint16_t>& values) {
  std::vector<std::uint8_t> row;
  for (std::uint16_t v : values) {
    row.push_back(static_cast<std::uint8_t>(v >> 8));
    row.push_back(static_cast<std::uint8_t>(v & 0xff));
  }
  return row;
}

// --- PNG ------------------------------------------------------------------------------------

// Pixel (row, col) of the hand-built test image; (0, 5) stands out, and 0x0102 vs 0x0201
// distinguishes byte orders.
std::uint16_t hand_value(int row, int col) {
  if (row == 0 && col == 5) return 0xabcd;
  return static_cast<std::uint16_t>(0x0102 + 1000 * row + 3 * col);
}

TEST(PngIo, DecodesHandBuiltBytesBigEndianRowMajorFromTopLeft) {
  constexpr int kWidth = 7, kHeight = 3;
  std::vector<std::vector<std::uint8_t>> rows;
  for (int r = 0; r < kHeight; ++r) {
    std::vector<std::uint16_t> values;
    for (int c = 0; c < kWidth; ++c) values.push_back(hand_value(r, c));
    rows.push_back(be16_row(values));
  }
  const Gray16Image image = decode_png_gray16(hand_png(kWidth, 16, 0, rows), "hand.png");
  ASSERT_EQ(image.width, kWidth);
  ASSERT_EQ(image.height, kHeight);
  EXPECT_EQ(image.value[5], 0xabcd);  // row 0 comes first, col 5 is its sixth sample
  EXPECT_EQ(image.value[0], 0x0102);
  for (int r = 0; r < kHeight; ++r) {
    for (int c = 0; c < kWidth; ++c) EXPECT_EQ(image.at(r, c), hand_value(r, c)) << r << "," << c;
  }
}

TEST(PngIo, WrittenFileReadsBackExactly) {
  TempDir tmp;
  std::mt19937_64 rng(7);
  std::uniform_int_distribution<int> sample(0, 65535);
  Gray16Image image(33, 17);
  for (auto& v : image.value) v = static_cast<std::uint16_t>(sample(rng));
  image.at(0, 0) = 0;
  image.at(16, 32) = 65535;
  image.at(0, 5) = 0x1234;
  const fs::path file = tmp.path() / "a.png";
  write_png_gray16(file, image);

  const std::vector<std::uint8_t> bytes = read_bytes(file);
  ASSERT_GT(bytes.size(), 33u);
  // IHDR straight after the signature: width, height big-endian, bit depth 16, colour type 0.
  EXPECT_EQ(std::string(bytes.begin() + 12, bytes.begin() + 16), "IHDR");
  EXPECT_EQ((bytes[16] << 24) | (bytes[17] << 16) | (bytes[18] << 8) | bytes[19], 33);
  EXPECT_EQ((bytes[20] << 24) | (bytes[21] << 16) | (bytes[22] << 8) | bytes[23], 17);
  EXPECT_EQ(bytes[24], 16);
  EXPECT_EQ(bytes[25], 0);

  const Gray16Image back = read_png_gray16(file, 33, 17);
  EXPECT_EQ(back.width, 33);
  EXPECT_EQ(back.height, 17);
  EXPECT_EQ(back.value, image.value);
  EXPECT_EQ(back.at(0, 5), 0x1234);
  EXPECT_FALSE(fs::exists(tmp.path() / ("a.png.tmp." + std::to_string(::getpid()))));
}

TEST(PngIo, RejectsEightBitGrey) {
  const auto png = hand_png(4, 8, 0, {{1, 2, 3, 4}, {5, 6, 7, 8}});
  EXPECT_INPUT_ERROR(decode_png_gray16(png, "eight.png"), "^eight\\.png: bit_depth: .*got 8-bit");
}

TEST(PngIo, RejectsRgb) {
  const auto png = hand_png(2, 16, 2, {be16_row({1, 2, 3, 4, 5, 6})});
  EXPECT_INPUT_ERROR(decode_png_gray16(png, "rgb.png"), "^rgb\\.png: color_type: .*RGB");
}

TEST(PngIo, RejectsWrongSizeTruncationCorruptionAndNonPng) {
  TempDir tmp;
  std::mt19937_64 rng(11);
  std::uniform_int_distribution<int> sample(0, 65535);
  Gray16Image image(64, 48);  // random samples barely compress: the file is large enough to cut
  for (auto& v : image.value) v = static_cast<std::uint16_t>(sample(rng));
  const std::vector<std::uint8_t> good = encode_png_gray16(image);

  EXPECT_INPUT_ERROR(decode_png_gray16(good, "s.png", 64, 64), "^s\\.png: size: image is 64x48");

  const std::vector<std::uint8_t> half(good.begin(), good.begin() + good.size() / 2);
  write_bytes(tmp.path() / "half.png", half);
  EXPECT_INPUT_ERROR(read_png_gray16(tmp.path() / "half.png", 64, 48), "half\\.png: image_data: .*truncated");

  const std::vector<std::uint8_t> no_end(good.begin(), good.end() - 12);  // IEND cut off
  EXPECT_INPUT_ERROR(decode_png_gray16(no_end, "noend.png"), "^noend\\.png: image_data: ");

  std::vector<std::uint8_t> flipped = good;
  flipped[good.size() / 2] ^= 0x40;  // inside IDAT: its CRC no longer matches
  EXPECT_INPUT_ERROR(decode_png_gray16(flipped, "crc.png"), "^crc\\.png: image_data: ");

  EXPECT_INPUT_ERROR(decode_png_gray16(std::vector<std::uint8_t>{'G', 'I', 'F', '8'}, "x.png"),
                     "^x\\.png: signature: not a PNG");
  EXPECT_INPUT_ERROR(read_png_gray16(tmp.path() / "missing.png"), "missing\\.png: cannot open");
}

TEST(PngIo, RandomlyCorruptedFilesNeverCrash) {
  std::mt19937_64 rng(12345);
  Gray16Image image(20, 10);
  for (std::size_t i = 0; i < image.value.size(); ++i) image.value[i] = static_cast<std::uint16_t>(i * 97);
  const std::vector<std::uint8_t> good = encode_png_gray16(image);
  std::uniform_int_distribution<std::size_t> position(0, good.size() - 1);
  std::uniform_int_distribution<int> byte(0, 255);
  int rejected = 0;
  for (int trial = 0; trial < 500; ++trial) {
    std::vector<std::uint8_t> bad = good;
    for (int k = 0; k < 1 + trial % 4; ++k) bad[position(rng)] = static_cast<std::uint8_t>(byte(rng));
    if (trial % 5 == 0) bad.resize(position(rng));
    try {
      const Gray16Image out = decode_png_gray16(bad, "fuzz.png", 20, 10);
      EXPECT_EQ(out.value.size(), 200u);  // a change in an ancillary place may be harmless
    } catch (const InputError&) {
      ++rejected;
    }
  }
  EXPECT_GT(rejected, 250);
}

// --- Range samples --------------------------------------------------------------------------

TEST(RangeSamples, FollowTheContract) {
  constexpr double kScale = 1e-4;
  EXPECT_EQ(range_to_sample(1.23456f, kScale), 12346);  // 12345.6 -> nearest unit
  EXPECT_EQ(range_to_sample(0.00012f, kScale), 1);
  EXPECT_EQ(range_to_sample(1e-9f, kScale), 1);         // a hit never becomes "no return"
  EXPECT_EQ(range_to_sample(6.5534f, kScale), 65534);
  EXPECT_EQ(range_to_sample(100.0f, kScale), 65534);    // clamped: 65535 means "beyond range"
  EXPECT_EQ(range_to_sample(RangeImage::kBeyondRange, kScale), 65535);
  EXPECT_EQ(range_to_sample(RangeImage::kNoReturn, kScale), 0);
  EXPECT_EQ(range_to_sample(std::numeric_limits<float>::quiet_NaN(), kScale), 0);
  EXPECT_EQ(range_to_sample(-1.0f, kScale), 0);
  EXPECT_EQ(range_to_sample(-std::numeric_limits<float>::infinity(), kScale), 0);
  EXPECT_EQ(range_to_sample(1.0f, 1e-3), 1000);
}

// --- pose_json ------------------------------------------------------------------------------

TEST(PoseJson, RpyRoundTripIncludingGimbalLock) {
  const Eigen::Vector3d rpy = rpy_rad_from_rotation(rotation_from_rpy(deg_to_rad(10), deg_to_rad(20), deg_to_rad(30)));
  EXPECT_NEAR(rpy.x(), deg_to_rad(10), 1e-14);
  EXPECT_NEAR(rpy.y(), deg_to_rad(20), 1e-14);
  EXPECT_NEAR(rpy.z(), deg_to_rad(30), 1e-14);

  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> angle(-kPi, kPi);
  std::vector<Eigen::Matrix3d> rotations;
  for (int i = 0; i < 200; ++i) {
    const double roll = angle(rng), pitch = angle(rng) / 2, yaw = angle(rng);
    rotations.push_back(rotation_from_rpy(roll, pitch, yaw));
  }
  for (double pitch : {kPi / 2, -kPi / 2, kPi / 2 - 1e-9, -kPi / 2 + 1e-13}) {
    rotations.push_back(rotation_from_rpy(0.7, pitch, -2.1));
  }
  for (const Eigen::Matrix3d& R : rotations) {
    const Eigen::Vector3d a = rpy_rad_from_rotation(R);
    EXPECT_LT((rotation_from_rpy(a.x(), a.y(), a.z()) - R).cwiseAbs().maxCoeff(), 1e-14);
    EXPECT_LE(std::abs(a.y()), kPi / 2 + 1e-15);
  }
  for (double pitch : {kPi / 2, -kPi / 2}) {
    const Eigen::Vector3d lock = rpy_rad_from_rotation(rotation_from_rpy(0.7, pitch, -2.1));
    EXPECT_EQ(lock.x(), 0.0);
    EXPECT_EQ(lock.y(), pitch);
  }

  Pose X = pose_from_xyz_rpy_deg({0.1, -0.2, 0.3}, {170, -45, 91});
  const Pose back = pose_from_json_rpy_deg(pose_to_json_rpy_deg(X), "f", "/mount");
  EXPECT_LT((back.matrix() - X.matrix()).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_INPUT_ERROR(pose_from_json_rpy_deg(json{{"xyz", {1, 2}}}, "f", "/mount"), "^f: /mount/xyz: ");
  EXPECT_INPUT_ERROR(pose_from_json_rpy_deg(json{{"rpy", {1, 2, 3}}}, "f", "/mount"), "^f: /mount/rpy: unknown key");
}

// --- Datasets -------------------------------------------------------------------------------

struct Fixture {
  ScannerConfig scanner;
  WorkspaceConfig workspace;
  Aabb object_bbox;
  std::vector<Scan> scans;
};

Fixture make_fixture(int scan_count) {
  Fixture f;
  f.scanner.width = 40;
  f.scanner.height = 30;
  f.scanner.fov_rad = deg_to_rad(60.0);
  f.scanner.min_range_m = 0.1;
  f.scanner.max_range_m = 4.0;
  f.scanner.noise_sigma_m = 0.002;
  f.scanner.breakdown_angle_rad = deg_to_rad(75.0);
  f.scanner.X_FS = pose_from_xyz_rpy_deg({0.01, 0.02, 0.05}, {0.5, -90.0, 12.0});
  f.workspace.box.min = {-1.5, -1.0, 0.0};
  f.workspace.box.max = {1.5, 1.25, 2.0};
  f.workspace.resolution_m = 0.025;
  f.object_bbox.min = {-0.3, -0.3, 0.0};
  f.object_bbox.max = {0.3, 0.3, 0.8};

  std::mt19937_64 rng(42);
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  std::uniform_real_distribution<float> range(0.1f, 4.0f);
  for (int i = 0; i < scan_count; ++i) {
    Scan s;
    s.index = i;
    const double qw = unit(rng), qx = unit(rng), qy = unit(rng), qz = unit(rng);
    Eigen::Quaterniond q(qw, qx, qy, qz);
    q.normalize();
    s.X_WS = Pose::Identity();
    s.X_WS.linear() = q.toRotationMatrix();
    const double x = unit(rng), y = unit(rng), z = 1.0 + unit(rng);  // declarations: in order
    s.X_WS.translation() = Eigen::Vector3d(x, y, z);
    for (double& a : s.joint_rad) a = 3.0 * unit(rng);
    s.image = RangeImage(f.scanner.width, f.scanner.height);
    for (float& r : s.image.range_m) r = range(rng);
    s.image.at(0, 0) = RangeImage::kNoReturn;
    s.image.at(0, 1) = RangeImage::kBeyondRange;
    s.image.at(0, 2) = std::numeric_limits<float>::quiet_NaN();
    s.image.at(0, 5) = 1.2345f + 0.1f * static_cast<float>(i);
    s.image.at(29, 39) = RangeImage::kBeyondRange;
    f.scans.push_back(s);
  }
  return f;
}

fs::path write_fixture(const fs::path& dir, const Fixture& f) {
  DatasetWriter writer(dir, f.scanner, f.workspace, f.object_bbox);
  for (const Scan& s : f.scans) writer.add(s);
  return dir;
}

double max_abs_diff(const Pose& a, const Pose& b) { return (a.matrix() - b.matrix()).cwiseAbs().maxCoeff(); }

TEST(Dataset, RoundTrip) {
  TempDir tmp;
  const Fixture f = make_fixture(3);
  const fs::path dir = write_fixture(tmp.path() / "ds", f);
  EXPECT_TRUE(fs::is_regular_file(dir / "scans" / "0002.png"));

  const Dataset d = read_dataset(dir);
  EXPECT_EQ(d.scanner.width, 40);
  EXPECT_EQ(d.scanner.height, 30);
  EXPECT_NEAR(d.scanner.fov_rad, deg_to_rad(60.0), 1e-15);
  EXPECT_EQ(d.scanner.min_range_m, 0.1);
  EXPECT_EQ(d.scanner.max_range_m, 4.0);
  EXPECT_EQ(d.scanner.noise_sigma_m, 0.002);
  EXPECT_NEAR(d.scanner.breakdown_angle_rad, deg_to_rad(75.0), 1e-15);
  EXPECT_LT(max_abs_diff(d.scanner.X_FS, f.scanner.X_FS), 1e-12);  // pitch -90: gimbal lock
  EXPECT_EQ(d.workspace.box.min, f.workspace.box.min);
  EXPECT_EQ(d.workspace.box.max, f.workspace.box.max);
  EXPECT_EQ(d.workspace.resolution_m, 0.025);
  EXPECT_EQ(d.object_bbox.min, f.object_bbox.min);
  EXPECT_EQ(d.object_bbox.max, f.object_bbox.max);
  EXPECT_EQ(d.range_scale_m, 0.0001);
  EXPECT_EQ(d.dir, dir);
  ASSERT_EQ(d.scans.size(), 3u);

  constexpr double kScale = 1e-4;
  for (std::size_t i = 0; i < 3; ++i) {
    const Scan& truth = f.scans[i];
    char name[32];
    std::snprintf(name, sizeof name, "scans/%04zu.png", i);
    EXPECT_EQ(d.scans[i].file, name);
    EXPECT_LT(max_abs_diff(d.scans[i].X_WS, truth.X_WS), 1e-12);
    for (int k = 0; k < 6; ++k) EXPECT_NEAR(d.scans[i].joint_rad[k], truth.joint_rad[k], 1e-12);

    // The stored samples, against the contract's rule computed here.
    const Gray16Image samples = read_png_gray16(dir / name);
    for (std::size_t p = 0; p < samples.value.size(); ++p) {
      const float r = truth.image.range_m[p];
      const long expected = std::isnan(r) || r == 0.0f ? 0 : std::isinf(r) ? 65535 : std::lround(r / kScale);
      ASSERT_EQ(samples.value[p], expected) << "scan " << i << " pixel " << p;
    }

    const Scan back = read_scan(d, i);
    EXPECT_EQ(back.index, static_cast<int>(i));
    EXPECT_LT(max_abs_diff(back.X_WS, truth.X_WS), 1e-12);
    ASSERT_EQ(back.image.width, 40);
    ASSERT_EQ(back.image.height, 30);
    EXPECT_EQ(back.image.at(0, 0), RangeImage::kNoReturn);
    EXPECT_EQ(back.image.at(0, 1), RangeImage::kBeyondRange);
    EXPECT_EQ(back.image.at(0, 2), RangeImage::kNoReturn);  // NaN is stored as no return
    EXPECT_EQ(back.image.at(29, 39), RangeImage::kBeyondRange);
    EXPECT_NEAR(back.image.at(0, 5), 1.2345 + 0.1 * i, kScale / 2 + 1e-6);
    for (std::size_t p = 0; p < back.image.size(); ++p) {
      const float r = truth.image.range_m[p];
      if (RangeImage::is_hit(r)) {
        ASSERT_NEAR(back.image.range_m[p], r, kScale / 2 + 1e-6) << "scan " << i << " pixel " << p;
      }
    }
  }
}

// The optional pose uncertainty: absent unless set, then written and read back; the schema
// rejects a non-positive value or an unknown key, naming the field.
TEST(Dataset, PoseSigmaRoundTripAndBadValues) {
  TempDir tmp;
  const Fixture f = make_fixture(2);
  const fs::path dir = write_fixture(tmp.path() / "ds", f);
  EXPECT_FALSE(read_dataset(dir).pose_sigma.has_value());
  EXPECT_EQ(read_text(dir / "dataset.json").find("pose_sigma"), std::string::npos);

  const fs::path dir2 = tmp.path() / "ds2";
  DatasetWriter writer(dir2, f.scanner, f.workspace, f.object_bbox);
  EXPECT_THROW(writer.set_pose_sigma(PoseSigma{-1.0, 0.001}), std::invalid_argument);
  EXPECT_THROW(writer.set_pose_sigma(PoseSigma{0.001, std::nan("")}), std::invalid_argument);
  writer.set_pose_sigma(PoseSigma{deg_to_rad(0.12), 0.0021});
  for (const Scan& scan : f.scans) writer.add(scan);
  const Dataset d = read_dataset(dir2);
  ASSERT_TRUE(d.pose_sigma.has_value());
  EXPECT_NEAR(d.pose_sigma->rotation_rad, deg_to_rad(0.12), 1e-15);
  EXPECT_EQ(d.pose_sigma->translation_m, 0.0021);
  EXPECT_EQ(d.scans.size(), 2u);

  json doc = json::parse(read_text(dir2 / "dataset.json"));
  EXPECT_NEAR(doc["pose_sigma"]["rotation_deg"].get<double>(), 0.12, 1e-12);
  doc["pose_sigma"]["rotation_deg"] = -0.1;
  write_text(dir2 / "dataset.json", doc.dump(2));
  EXPECT_INPUT_ERROR(read_dataset(dir2), "dataset\\.json: .*pose_sigma/rotation_deg");
  doc["pose_sigma"]["rotation_deg"] = 0.1;
  doc["pose_sigma"]["roll_deg"] = 0.1;
  write_text(dir2 / "dataset.json", doc.dump(2));
  EXPECT_INPUT_ERROR(read_dataset(dir2), "dataset\\.json: .*pose_sigma");
  doc["pose_sigma"].erase("roll_deg");
  doc["pose_sigma"].erase("translation_m");
  write_text(dir2 / "dataset.json", doc.dump(2));
  EXPECT_INPUT_ERROR(read_dataset(dir2), "dataset\\.json: .*pose_sigma");
}

TEST(Dataset, IsValidAfterEveryStep) {
  TempDir tmp;
  const Fixture f = make_fixture(3);
  const fs::path dir = tmp.path() / "ds";
  DatasetWriter writer(dir, f.scanner, f.workspace, f.object_bbox);
  EXPECT_EQ(read_dataset(dir).scans.size(), 0u);
  for (std::size_t i = 0; i < f.scans.size(); ++i) {
    writer.add(f.scans[i]);
    EXPECT_EQ(read_dataset(dir).scans.size(), i + 1);
  }
  for (const auto& entry : fs::recursive_directory_iterator(dir)) {
    EXPECT_EQ(entry.path().string().find(".tmp."), std::string::npos) << entry.path();
  }
  EXPECT_THROW(writer.add(Scan{}), std::invalid_argument);  // 0x0 image, scanner is 40x30
  EXPECT_EQ(read_dataset(dir).scans.size(), 3u);
}

TEST(Dataset, ScanOriginRoundTripsAndIsOptional) {
  TempDir tmp;
  const Fixture f = make_fixture(3);
  const fs::path dir = tmp.path() / "ds";
  {
    DatasetWriter writer(dir, f.scanner, f.workspace, f.object_bbox);
    writer.add(f.scans[0], ScanOrigin{"initial", std::nullopt, 0.0, 0.0, 1.0});
    writer.add(f.scans[1], ScanOrigin{"modeling", std::uint64_t{4194303}, 1.25, 3.5, 25.0});
    writer.add(f.scans[2]);  // no provenance: the fields are left out of the file
  }
  const json doc = json::parse(read_text(dir / "dataset.json"));
  EXPECT_EQ(doc["scans"][1]["kind"], "modeling");
  EXPECT_EQ(doc["scans"][1]["view_flat_index"], 4194303);
  EXPECT_FALSE(doc["scans"][2].contains("kind"));
  EXPECT_FALSE(doc["scans"][2].contains("view_flat_index"));
  EXPECT_FALSE(doc["scans"][2].contains("path_length_rad"));
  const Dataset d = read_dataset(dir);
  EXPECT_EQ(d.scans[0].origin.kind, "initial");
  EXPECT_FALSE(d.scans[0].origin.view_flat_index.has_value());
  EXPECT_EQ(d.scans[0].origin.path_length_rad, 0.0);
  EXPECT_EQ(d.scans[1].origin.kind, "modeling");
  EXPECT_EQ(d.scans[1].origin.view_flat_index, std::uint64_t{4194303});
  EXPECT_EQ(d.scans[1].origin.path_length_rad, 1.25);
  EXPECT_EQ(d.scans[0].origin.motion_s, 0.0);
  EXPECT_EQ(d.scans[0].origin.scan_s, 1.0);
  EXPECT_EQ(d.scans[1].origin.motion_s, 3.5);
  EXPECT_EQ(d.scans[1].origin.scan_s, 25.0);
  EXPECT_EQ(d.scans[2].origin.kind, "");
  EXPECT_FALSE(d.scans[2].origin.path_length_rad.has_value());
  EXPECT_FALSE(d.scans[2].origin.motion_s.has_value());
  EXPECT_FALSE(d.scans[2].origin.scan_s.has_value());
  EXPECT_FALSE(doc["scans"][2].contains("motion_s"));
}

TEST(Dataset, WriterContinuesARecordedDataset) {
  TempDir tmp;
  const Fixture f = make_fixture(3);
  const fs::path dir = tmp.path() / "ds";
  {
    DatasetWriter writer(dir, f.scanner, f.workspace, f.object_bbox);
    writer.add(f.scans[0], ScanOrigin{"initial", std::nullopt, 0.0, {}, {}});
  }
  // A kill between a PNG and its dataset.json leaves an unlisted PNG: it is overwritten.
  write_bytes(dir / "scans" / "0001.png", {1, 2, 3});
  DatasetWriter more(read_dataset(dir));
  EXPECT_EQ(read_dataset(dir).scans.size(), 1u);  // nothing written until the next add
  more.add(f.scans[1], ScanOrigin{"exploration", std::nullopt, 2.0, {}, {}});
  more.add(f.scans[2]);
  const Dataset d = read_dataset(dir);
  ASSERT_EQ(d.scans.size(), 3u);
  EXPECT_EQ(d.scans[0].origin.kind, "initial");
  EXPECT_EQ(d.scans[1].origin.kind, "exploration");
  EXPECT_EQ(d.scans[1].file, "scans/0001.png");
  for (std::size_t i = 0; i < 3; ++i) {
    const Scan back = read_scan(d, i);
    EXPECT_NEAR(back.image.at(0, 5), 1.2345 + 0.1 * i, 1e-4);
  }
}

TEST(Dataset, HandWrittenMinimalFileGetsTheDefaults) {
  TempDir tmp;
  write_text(tmp.path() / "dataset.json", R"({
    "scanner": {},
    "workspace": {"min": [-1, -1, 0], "max": [1, 1, 2]},
    "object_bbox": {"min": [-0.2, -0.2, 0], "max": [0.2, 0.2, 0.5]},
    "scans": []
  })");
  const Dataset d = read_dataset(tmp.path());
  const ScannerConfig defaults;
  EXPECT_EQ(d.scanner.width, 256);
  EXPECT_EQ(d.scanner.height, 256);
  EXPECT_NEAR(d.scanner.fov_rad, 45.0 * kPi / 180.0, 1e-15);
  EXPECT_EQ(d.scanner.min_range_m, 0.05);
  EXPECT_EQ(d.scanner.max_range_m, 3.0);
  EXPECT_EQ(d.scanner.noise_sigma_m, 0.001);
  EXPECT_NEAR(d.scanner.breakdown_angle_rad, 70.0 * kPi / 180.0, 1e-15);
  EXPECT_TRUE(d.scanner.X_FS.isApprox(Pose::Identity()));
  EXPECT_EQ(d.workspace.resolution_m, 0.02);
  EXPECT_EQ(d.range_scale_m, 0.0001);
  EXPECT_TRUE(d.scans.empty());
}

TEST(Dataset, SchemaDefaultsEqualStructDefaults) {
  const json schema = json::parse(embedded::kSchema_dataset);
  const json& s = schema["properties"]["scanner"]["properties"];
  const ScannerConfig c;
  EXPECT_EQ(s["width"]["default"].get<int>(), c.width);
  EXPECT_EQ(s["height"]["default"].get<int>(), c.height);
  EXPECT_NEAR(deg_to_rad(s["fov_deg"]["default"].get<double>()), c.fov_rad, 1e-15);
  EXPECT_EQ(s["min_range_m"]["default"].get<double>(), c.min_range_m);
  EXPECT_EQ(s["max_range_m"]["default"].get<double>(), c.max_range_m);
  EXPECT_EQ(s["noise_sigma_m"]["default"].get<double>(), c.noise_sigma_m);
  EXPECT_NEAR(deg_to_rad(s["breakdown_angle_deg"]["default"].get<double>()), c.breakdown_angle_rad, 1e-15);
  EXPECT_EQ(schema["properties"]["workspace"]["properties"]["resolution_m"]["default"].get<double>(),
            WorkspaceConfig{}.resolution_m);
  EXPECT_EQ(schema["properties"]["range_scale_m"]["default"].get<double>(), Dataset{}.range_scale_m);
}

// Each case starts from a good dataset written by DatasetWriter and breaks one thing.
class DatasetErrors : public ::testing::Test {
 protected:
  void SetUp() override { write_fixture(dir_, make_fixture(3)); }
  json document() const { return json::parse(read_text(dir_ / "dataset.json")); }
  void set_document(const json& doc) const { write_text(dir_ / "dataset.json", doc.dump(2)); }

  TempDir tmp_;
  fs::path dir_ = tmp_.path() / "ds";
};

TEST_F(DatasetErrors, TruncatedPng) {
  const fs::path png = dir_ / "scans" / "0001.png";
  const auto bytes = read_bytes(png);
  write_bytes(png, std::vector<std::uint8_t>(bytes.begin(), bytes.begin() + bytes.size() / 2));
  const Dataset d = read_dataset(dir_);
  EXPECT_INPUT_ERROR(read_scan(d, 1), "scans/0001\\.png: image_data: .*truncated");
}

TEST_F(DatasetErrors, WrongImageSize) {
  write_png_gray16(dir_ / "scans" / "0000.png", Gray16Image(30, 40));  // transposed
  const Dataset d = read_dataset(dir_);
  EXPECT_INPUT_ERROR(read_scan(d, 0), "scans/0000\\.png: size: image is 30x40 .*expected 40x30");
}

TEST_F(DatasetErrors, EightBitPng) {
  std::vector<std::vector<std::uint8_t>> rows(30, std::vector<std::uint8_t>(40, 7));
  write_bytes(dir_ / "scans" / "0000.png", hand_png(40, 8, 0, rows));
  EXPECT_INPUT_ERROR(read_range_image(dir_ / "scans" / "0000.png", read_dataset(dir_)),
                     "scans/0000\\.png: bit_depth: .*8-bit");
}

TEST_F(DatasetErrors, MissingPng) {
  fs::remove(dir_ / "scans" / "0002.png");
  EXPECT_INPUT_ERROR(read_dataset(dir_), "dataset\\.json: /scans/2/file: no such file scans/0002\\.png");
}

TEST_F(DatasetErrors, NonFiniteNumber) {
  json doc = document();
  doc["scans"][1]["joint_deg"][2] = 424242.5;  // a marker to replace in the text
  std::string text = doc.dump(2);
  text.replace(text.find("424242.5"), 8, "1e999");
  write_text(dir_ / "dataset.json", text);
  EXPECT_INPUT_ERROR(read_dataset(dir_), "dataset\\.json: /scans/1/joint_deg/2: number 1e999 .*not finite");

  std::string text2 = read_text(dir_ / "dataset.json");
  text2.replace(text2.find("1e999"), 5, "1");
  text2.replace(text2.find("\"range_scale_m\": 0.0001"), 23, "\"range_scale_m\": -1e999");
  write_text(dir_ / "dataset.json", text2);
  EXPECT_INPUT_ERROR(read_dataset(dir_), "dataset\\.json: /range_scale_m: number -1e999 ");
}

TEST_F(DatasetErrors, UnknownKey) {
  json doc = document();
  doc["scanner"]["fov"] = 45;
  set_document(doc);
  EXPECT_INPUT_ERROR(read_dataset(dir_), "dataset\\.json: /scanner/fov: unknown key");

  doc = document();
  doc["scans"][0]["pose"] = json::object();
  set_document(doc);
  EXPECT_INPUT_ERROR(read_dataset(dir_), "dataset\\.json: /scans/0/pose: unknown key");
}

TEST_F(DatasetErrors, BadScanOrigin) {
  const json good = document();
  json doc = good;
  doc["scans"][1]["kind"] = "survey";
  set_document(doc);
  EXPECT_INPUT_ERROR(read_dataset(dir_), "dataset\\.json: /scans/1/kind: ");

  doc = good;
  doc["scans"][1]["view_flat_index"] = -3;
  set_document(doc);
  EXPECT_INPUT_ERROR(read_dataset(dir_), "dataset\\.json: /scans/1/view_flat_index: ");

  doc = good;
  doc["scans"][1]["view_flat_index"] = 2.5;
  set_document(doc);
  EXPECT_INPUT_ERROR(read_dataset(dir_), "dataset\\.json: /scans/1/view_flat_index: ");

  doc = good;
  doc["scans"][2]["path_length_rad"] = -1.0;
  set_document(doc);
  EXPECT_INPUT_ERROR(read_dataset(dir_), "dataset\\.json: /scans/2/path_length_rad: ");
}

TEST_F(DatasetErrors, ScanFileOutsideTheDataset) {
  write_bytes(tmp_.path() / "outside.png", read_bytes(dir_ / "scans" / "0000.png"));
  json doc = document();
  doc["scans"][0]["file"] = "../outside.png";  // exists, but outside
  set_document(doc);
  EXPECT_INPUT_ERROR(read_dataset(dir_), "dataset\\.json: /scans/0/file: .*leaves the dataset folder");

  doc["scans"][0]["file"] = "scans/../../outside.png";
  set_document(doc);
  EXPECT_INPUT_ERROR(read_dataset(dir_), "dataset\\.json: /scans/0/file: .*leaves the dataset folder");

  doc["scans"][0]["file"] = (tmp_.path() / "outside.png").string();
  set_document(doc);
  EXPECT_INPUT_ERROR(read_dataset(dir_), "dataset\\.json: /scans/0/file: .*must be a path relative");

  doc["scans"][0]["file"] = "scans/./../scans/0000.png";  // stays inside: fine
  set_document(doc);
  EXPECT_EQ(read_dataset(dir_).scans.size(), 3u);
}

TEST_F(DatasetErrors, SemanticChecks) {
  json doc = document();
  doc["scans"][2]["scanner_pose"]["quat_wxyz"] = {1.0, 1.0, 0.0, 0.0};
  set_document(doc);
  EXPECT_INPUT_ERROR(read_dataset(dir_), "dataset\\.json: /scans/2/scanner_pose/quat_wxyz: quaternion norm");

  doc = document();
  doc["object_bbox"]["max"][2] = 5.0;
  set_document(doc);
  EXPECT_INPUT_ERROR(read_dataset(dir_), "dataset\\.json: /object_bbox: must lie inside the workspace");

  doc = document();
  doc["workspace"]["min"][0] = 2.0;
  set_document(doc);
  EXPECT_INPUT_ERROR(read_dataset(dir_), "dataset\\.json: /workspace: min must be less than max");

  doc = document();
  doc["scanner"]["min_range_m"] = 10.0;
  set_document(doc);
  EXPECT_INPUT_ERROR(read_dataset(dir_), "dataset\\.json: /scanner/max_range_m: must be greater");

  doc = document();
  doc["scans"][0]["joint_deg"] = {1, 2, 3};
  set_document(doc);
  EXPECT_INPUT_ERROR(read_dataset(dir_), "dataset\\.json: /scans/0/joint_deg");

  fs::remove(dir_ / "dataset.json");
  EXPECT_INPUT_ERROR(read_dataset(dir_), "dataset\\.json: cannot open");
}

}  // namespace
}  // namespace insitu
