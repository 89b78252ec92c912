// The landmark registry YAML: round trip, strict errors with line numbers.
#include <gtest/gtest.h>

#include <cmath>

#include "map_test_support.hpp"
#include "qrlandmark/map.hpp"

namespace qrl::map {
namespace {

Registry sample_registry() {
  Registry r;
  RegistryEntry a;
  a.id = 3;
  a.kind = LandmarkKind::Navigation;
  a.name = "kitchen door";
  a.map_T_landmark = placement_pose({'P', 1, {0, 150, 120, 0}});
  RegistryEntry b;
  b.id = 17;
  b.kind = LandmarkKind::Object;
  b.map_T_landmark.linear() =
      Eigen::AngleAxisd(0.3, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  b.map_T_landmark.translation() = Eigen::Vector3d(1.0 / 3.0, -2.25, 0.8);
  Matrix6d C = Matrix6d::Zero();
  C.diagonal() << 1e-4, 2e-4, 3e-4, 1e-3, 2e-3, 3e-3;
  C(0, 1) = C(1, 0) = 5e-5;
  b.covariance = C;
  r.landmarks = {a, b};
  return r;
}

std::string error_of(const std::string& yaml) {
  try {
    parse_registry(yaml, "reg.yaml");
  } catch (const Error& e) {
    return e.what();
  }
  return "(no error)";
}

TEST(Registry, RoundTrip) {
  const Registry r = sample_registry();
  const std::string text = to_yaml(r);
  const Registry back = parse_registry(text, "mem");
  ASSERT_EQ(back.landmarks.size(), 2u);
  for (std::size_t i = 0; i < 2; ++i) {
    const RegistryEntry &x = r.landmarks[i], &y = back.landmarks[i];
    EXPECT_EQ(x.id, y.id);
    EXPECT_EQ(x.kind, y.kind);
    EXPECT_EQ(x.name, y.name);
    EXPECT_LT((x.map_T_landmark.matrix() - y.map_T_landmark.matrix()).cwiseAbs().maxCoeff(), 1e-15);
    EXPECT_EQ(x.map_T_landmark.translation(), y.map_T_landmark.translation());  // exact doubles
    EXPECT_EQ(x.covariance.has_value(), y.covariance.has_value());
    if (x.covariance) {
      EXPECT_EQ(*x.covariance, *y.covariance);
    }
    EXPECT_GT(y.line, 0);
  }
  // Writing what was read again reads back the same (quaternions through a rotation matrix keep
  // their value to the last bits, not necessarily their shortest spelling).
  const Registry again = parse_registry(to_yaml(back), "mem2");
  for (std::size_t i = 0; i < 2; ++i) {
    EXPECT_LT((again.landmarks[i].map_T_landmark.matrix() - r.landmarks[i].map_T_landmark.matrix())
                  .cwiseAbs()
                  .maxCoeff(),
              1e-15);
  }
  EXPECT_EQ(back.find(17)->kind, LandmarkKind::Object);
  EXPECT_EQ(back.find(99), nullptr);

  test::TempDir dir;
  write_registry(dir / "reg.yaml", r);
  EXPECT_EQ(read_registry(dir / "reg.yaml").landmarks[1].covariance, r.landmarks[1].covariance);
  EXPECT_NE(read_file(dir / "reg.yaml").find("xyz: [0.3333333333333333, -2.25, 0.8]"), std::string::npos);
}

TEST(Registry, HandWrittenWithRpy) {
  const Registry r = parse_registry(R"(version: 1
landmarks:
  - id: 5
    kind: navigation
    map_T_landmark:
      xyz: [1, 2, 1.2]
      rpy: [0, 0, 1.5707963267948966]
  - id: 6
    kind: object
    name: ~
    map_T_landmark: {xyz: [0, 0, 0], quat: [0, 0, 0.7071, 0.7071]}
)",
                                    "mem");
  ASSERT_EQ(r.landmarks.size(), 2u);
  EXPECT_EQ(r.frame, "map");
  const Eigen::Matrix3d Rz = Eigen::AngleAxisd(kPi / 2, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  EXPECT_TRUE(r.landmarks[0].map_T_landmark.linear().isApprox(Rz, 1e-12));
  EXPECT_TRUE(r.landmarks[1].map_T_landmark.linear().isApprox(Rz, 1e-12));  // 4-decimal quaternion normalised
  EXPECT_EQ(r.landmarks[0].line, 3);
  EXPECT_EQ(r.landmarks[1].line, 8);
  EXPECT_TRUE(r.landmarks[1].name.empty());
}

// Found by fuzz_registry (its first property was too strict): a registry read from rpy and a 4-decimal
// quaternion and written back reads back with the same ids, kinds, names and xyz exactly and the same
// rotation to rounding, but not bit for bit (the rotation is rewritten as a quaternion).
TEST(Registry, RewrittenRpyRegistryKeepsEverythingButRotationBits) {
  const Registry r = parse_registry(R"(version: 1
landmarks:
  - id: 5
    kind: navigation
    map_T_landmark:
      xyz: [1, 2, 1.2]
      rpy: [0, 0, 1.5707963267948966]
  - id: 6
    kind: object
    name: ~
    map_T_landmark: {xyz: [0, 0, 0], quat: [0, 0, 0.7071, 0.7071]}
)",
                                    "fuzz seed");
  const Registry again = parse_registry(to_yaml(r), "written");
  ASSERT_EQ(again.landmarks.size(), 2u);
  for (std::size_t i = 0; i < 2; ++i) {
    EXPECT_EQ(again.landmarks[i].id, r.landmarks[i].id);
    EXPECT_EQ(again.landmarks[i].kind, r.landmarks[i].kind);
    EXPECT_EQ(again.landmarks[i].name, r.landmarks[i].name);
    EXPECT_EQ(again.landmarks[i].map_T_landmark.translation(), r.landmarks[i].map_T_landmark.translation());
    EXPECT_TRUE(again.landmarks[i].map_T_landmark.linear().isApprox(r.landmarks[i].map_T_landmark.linear(), 1e-12));
  }
}

// Found by fuzz_registry: a name of bytes that are not UTF-8 was accepted, then written back escaped
// as code points and read back as other bytes. Refused now; real UTF-8 names round-trip exactly.
TEST(Registry, NamesMustBeUtf8) {
  const std::string head = "version: 1\nlandmarks:\n  - id: 3\n    kind: object\n    name: ";
  const std::string tail = "\n    map_T_landmark: {xyz: [0, 0, 0], quat: [0, 0, 0, 1]}\n";
  for (const std::string bad : {"\xb2\xb2\xb2~", "ab\xc3", "\xc0\xaf", "\xed\xa0\x80", "\xf5\x80\x80\x80"}) {
    try {
      parse_registry(head + bad + tail, "reg.yaml");
      ADD_FAILURE() << "accepted a name that is not UTF-8";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find("landmarks[0].name: not valid UTF-8"), std::string::npos) << e.what();
    }
  }
  const Registry r = parse_registry(head + "\"K\xc3\xbc" "che \xe2\x98\x95 \xf0\x9f\x8f\xa0\"" + tail, "reg.yaml");
  ASSERT_EQ(r.landmarks.size(), 1u);
  EXPECT_EQ(r.landmarks[0].name, "K\xc3\xbc" "che \xe2\x98\x95 \xf0\x9f\x8f\xa0");
  EXPECT_EQ(parse_registry(to_yaml(r), "again").landmarks[0].name, r.landmarks[0].name);
}

TEST(Registry, ErrorsNameLineAndField) {
  const std::string head = "version: 1\nlandmarks:\n";
  const std::string good_pose = "    map_T_landmark: {xyz: [0, 0, 1], quat: [0, 0, 0, 1]}\n";
  struct Case {
    std::string yaml, expect1, expect2;
  };
  const std::vector<Case> cases = {
      {"version: 1\nlandmarks: [\n", "reg.yaml:", "syntax"},
      {"landmarks: []\n", "reg.yaml:1:1", "missing key 'version'"},
      {"version: 2\nlandmarks: []\n", "reg.yaml:1:10", "unsupported version"},
      {"version: 1\nlandmarks: []\nextra: 1\n", "reg.yaml:3:1", "unknown key 'extra'"},
      {"version: 1\nlandmarks: 3\n", "reg.yaml:2:12", "expected a sequence"},
      {head + "  - id: 1\n    kind: navigation\n", "reg.yaml:3:5",
       "landmarks[0]: missing key 'map_T_landmark'"},
      {head + "  - id: x\n    kind: navigation\n" + good_pose, "reg.yaml:3:9",
       "landmarks[0].id: expected an integer"},
      {head + "  - id: -4\n    kind: navigation\n" + good_pose, "reg.yaml:3:9",
       "landmarks[0].id: must be in"},
      {head + "  - id: 1\n    kind: beacon\n" + good_pose, "reg.yaml:4:11", "'beacon' is neither"},
      {head + "  - id: 1\n    kind: object\n    colour: red\n" + good_pose, "reg.yaml:5:5",
       "unknown key 'colour'"},
      {head + "  - id: 1\n    kind: object\n" + good_pose + "  - id: 1\n    kind: object\n" + good_pose,
       "reg.yaml:6:9", "duplicate id 1 (also at line 3)"},
      {head + "  - id: 1\n    kind: object\n    map_T_landmark: {xyz: [0, 1], quat: [0, 0, 0, 1]}\n",
       "reg.yaml:5:27", "map_T_landmark.xyz: expected 3 numbers, got 2"},
      {head + "  - id: 1\n    kind: object\n    map_T_landmark: {xyz: [0, a, 1], quat: [0, 0, 0, 1]}\n",
       "reg.yaml:5:31", "map_T_landmark.xyz[1]: expected a finite number, got the scalar 'a'"},
      {head + "  - id: 1\n    kind: object\n    map_T_landmark: {xyz: [0, 0, 1], quat: [0, 0, 0, 2]}\n",
       "reg.yaml:5:44", "quat: norm 2 is not 1"},
      {head + "  - id: 1\n    kind: object\n    map_T_landmark: {xyz: [0, 0, 1], quat: [0, 0, 0, 1], rpy: "
              "[0, 0, 0]}\n",
       "reg.yaml:5:", "either quat or rpy, not both"},
      {head + "  - id: 1\n    kind: object\n    map_T_landmark: {xyz: [0, 0, 1]}\n", "reg.yaml:5:21",
       "missing key 'quat'"},
      {head + "  - id: 1\n    kind: object\n    map_T_landmark: {xyz: [0, 0, 1], quat: [0, 0, 0, 1], "
              "covariance: [1, 2]}\n",
       "reg.yaml:5:", "covariance: expected 36 numbers"},
  };
  for (const auto& c : cases) {
    const std::string e = error_of(c.yaml);
    EXPECT_NE(e.find(c.expect1), std::string::npos) << c.yaml << "\n-> " << e;
    EXPECT_NE(e.find(c.expect2), std::string::npos) << c.yaml << "\n-> " << e;
  }
  // A covariance that is not positive semi-definite.
  std::string cov = "[";
  for (int i = 0; i < 36; ++i) cov += std::string(i ? ", " : "") + (i % 7 == 0 ? "-1" : "0");
  cov += "]";
  const std::string e = error_of(head +
                                 "  - id: 1\n    kind: object\n    map_T_landmark: {xyz: [0, 0, 1], "
                                 "quat: [0, 0, 0, 1], covariance: " +
                                 cov + "}\n");
  EXPECT_NE(e.find("positive semi-definite"), std::string::npos) << e;
  EXPECT_THROW(read_registry("/nonexistent/registry.yaml"), Error);
}

TEST(Registry, ValidateRefusesBadRegistries) {
  Registry r = sample_registry();
  r.landmarks[1].id = 3;
  EXPECT_NE(r.validate().find("duplicate"), std::string::npos);
  EXPECT_THROW(to_yaml(r), Error);
  r = sample_registry();
  r.landmarks[0].map_T_landmark.linear() *= 2.0;
  EXPECT_NE(r.validate().find("rotation"), std::string::npos);
}

}  // namespace
}  // namespace qrl::map
