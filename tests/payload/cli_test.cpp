// `qrlandmark payload parse|encode` through the built CLI: outputs and exit codes 0/1/2.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <nlohmann/json.hpp>

#include "payload/fixtures.hpp"
#include "qrlandmark/common.hpp"

namespace qrl::payload {
namespace {

namespace fs = std::filesystem;
using test::kFridgeText;
using test::kRoomText;

std::string shell_quote(const std::string& s) {
  std::string out = "'";
  for (char c : s) out += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return out + "'";
}

class PayloadCli : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("qrl_payload_cli_" + std::to_string(::getpid()) + "_" +
                                        ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override {
    std::error_code ec;
    fs::remove_all(dir_, ec);
  }

  struct Run {
    int rc = -1;
    std::string out, err;
  };

  // Runs the CLI with `args` (already shell-quoted); stdin from `input` (a file in dir_) or empty.
  Run run(const std::string& args, const std::string& input = "") const {
    const fs::path out = dir_ / "stdout", err = dir_ / "stderr";
    const std::string in = input.empty() ? "/dev/null" : (dir_ / input).string();
    const std::string cmd = shell_quote(QRL_CLI_PATH) + " " + args + " <" + shell_quote(in) + " >" +
                            shell_quote(out.string()) + " 2>" + shell_quote(err.string());
    const int status = std::system(cmd.c_str());
    Run r;
    r.rc = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
    r.out = read_file(out);
    r.err = read_file(err);
    return r;
  }

  std::string file(const std::string& name, const std::string& content) const {
    write_file_atomic(dir_ / name, content);
    return (dir_ / name).string();
  }

  fs::path dir_;
};

TEST_F(PayloadCli, ParsePrintsTheFieldsAsJson) {
  const Run r = run("payload parse " + shell_quote(kFridgeText));
  ASSERT_EQ(r.rc, 0) << r.err;
  const nlohmann::json j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j, to_json(test::fridge()));
  EXPECT_EQ(j["kind"], "object");

  const Run nav = run("payload parse " + shell_quote(kRoomText));
  ASSERT_EQ(nav.rc, 0) << nav.err;
  EXPECT_EQ(nlohmann::json::parse(nav.out)["kind"], "navigation");
}

TEST_F(PayloadCli, MalformedPayloadExitsOneWithTheParseError) {
  const Run r = run("payload parse " + shell_quote(test::overwrite(kFridgeText, 11, "fr idge ")));
  EXPECT_EQ(r.rc, 1);
  EXPECT_TRUE(r.out.empty());
  EXPECT_NE(r.err.find("field 'name' at byte 13"), std::string::npos) << r.err;
}

TEST_F(PayloadCli, FilesAndStdinTolerateOneTrailingNewline) {
  file("lf.txt", kFridgeText + "\n");
  file("crlf.txt", kRoomText + "\r\n");
  file("two.txt", kFridgeText + "\n\n");
  EXPECT_EQ(run("payload parse --file " + shell_quote((dir_ / "lf.txt").string())).rc, 0);
  EXPECT_EQ(run("payload parse --file " + shell_quote((dir_ / "crlf.txt").string())).rc, 0);
  EXPECT_EQ(run("payload parse --file -", "lf.txt").rc, 0);
  EXPECT_EQ(run("payload parse -", "lf.txt").rc, 0);
  const Run two = run("payload parse --file " + shell_quote((dir_ / "two.txt").string()));
  EXPECT_EQ(two.rc, 1);
  EXPECT_NE(two.err.find("field 'end' at byte 93"), std::string::npos) << two.err;
  EXPECT_EQ(run("payload parse --file " + shell_quote((dir_ / "missing.txt").string())).rc, 1);
}

TEST_F(PayloadCli, EncodeFromFlagsPrintsTheExactText) {
  const Run o = run(
      "payload encode object --id 1 --name fridge --size 60x70x180 --items cup,bottle,milk --room kitchen "
      "--attrs cold,white,tall");
  ASSERT_EQ(o.rc, 0) << o.err;
  EXPECT_EQ(o.out, kFridgeText + "\n");
  EXPECT_TRUE(o.err.empty()) << o.err;

  const Run n = run(
      "payload encode nav --room 500x400 --item w1:0,0,500,0 --item d1:250,0,90,1 --item b1:100,200,50,30 "
      "--item P1:250,0,150,90");
  ASSERT_EQ(n.rc, 0) << n.err;
  EXPECT_EQ(n.out, kRoomText + "\n");
}

TEST_F(PayloadCli, EncodeWarnsAboutAbbreviationsAndWritesExactFiles) {
  const std::string out = (dir_ / "p.txt").string();
  const Run r = run("payload encode object --id 1 --name refrigerator --size 60x70x180 --room kitchen -o " +
                    shell_quote(out));
  ASSERT_EQ(r.rc, 0) << r.err;
  EXPECT_NE(r.err.find("name 'refrigerator' abbreviated to 'refrgrtr'"), std::string::npos) << r.err;
  const std::string text = read_file(out);
  EXPECT_EQ(text.size(), kObjectPayloadBytes);  // no newline in the file
  EXPECT_EQ(text.substr(11, 8), "refrgrtr");
}

TEST_F(PayloadCli, EncodeFromJsonRoundTripsTheParseOutput) {
  const Run parsed = run("payload parse " + shell_quote(kRoomText));
  ASSERT_EQ(parsed.rc, 0);
  const std::string json_path = file("room.json", parsed.out);
  const Run viaflag = run("payload encode --json " + shell_quote(json_path));
  ASSERT_EQ(viaflag.rc, 0) << viaflag.err;
  EXPECT_EQ(viaflag.out, kRoomText + "\n");
  const Run viastdin = run("payload encode", "room.json");
  ASSERT_EQ(viastdin.rc, 0) << viastdin.err;
  EXPECT_EQ(viastdin.out, kRoomText + "\n");
}

TEST_F(PayloadCli, BadJsonExitsOne) {
  file("syntax.json", "{\"kind\": \"object\",");
  const Run syntax = run("payload encode", "syntax.json");
  EXPECT_EQ(syntax.rc, 1);
  EXPECT_NE(syntax.err.find("invalid JSON"), std::string::npos) << syntax.err;

  nlohmann::json j = to_json(test::room());
  j["items"][1]["values"][3] = 7;
  file("field.json", j.dump());
  const Run field = run("payload encode --json " + shell_quote((dir_ / "field.json").string()));
  EXPECT_EQ(field.rc, 1);
  EXPECT_NE(field.err.find("field 'items[1].values[3]'"), std::string::npos) << field.err;
}

TEST_F(PayloadCli, BadFlagValuesAreUsageErrors) {
  const std::string obj = "payload encode object --room kitchen ";
  struct Case {
    std::string args;
    std::string err_part;
  };
  const std::vector<Case> cases = {
      {obj + "--id 1 --name fridge --size 60x70", "--size: field 'size' at byte 5"},
      {obj + "--id 1000 --name fridge --size 60x70x180", "--id: field 'id'"},
      {obj + "--id one --name fridge --size 60x70x180", "--id"},  // CLI11's own error
      {obj + "--id 1 --name 'fr idge' --size 60x70x180", "--name: field 'name'"},
      {obj + "--id 1 --name fridge --size 60x70x180 --items a,b,c,d", "--items: list 'a,b,c,d'"},
      {obj + "--id 1 --name fridge --size 60x70x180 --attrs 'c*d'", "--attrs: field 'attributes[0]'"},
      {"payload encode object --id 1 --size 1x1x1 --room kitchen", "--name"},  // required
      {"payload encode nav --room 500", "--room: field 'room' at byte 3"},
      {"payload encode nav --room 500x400 --item d1:250,0,90,2", "--item #1: field 'item.values[3]'"},
      {"payload encode nav --room 500x400 --item w1:0,0,500,0 --item b1:600,0,10,10",
       "--item #2: field 'item[1].values[0]'"},
      {"payload encode --json x.json nav --room 500x400", "cannot be combined"},
      {"payload parse", "TEXT or --file"},
      {"payload parse " + shell_quote(kFridgeText) + " --file x.txt", "excludes"},
  };
  for (const Case& c : cases) {
    const Run r = run(c.args);
    EXPECT_EQ(r.rc, 2) << c.args << "\n" << r.err;
    EXPECT_NE(r.err.find(c.err_part), std::string::npos) << c.args << "\n" << r.err;
    EXPECT_TRUE(r.out.empty()) << c.args;
  }
}

}  // namespace
}  // namespace qrl::payload
