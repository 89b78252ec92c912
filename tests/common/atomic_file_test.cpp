#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <filesystem>

#include "qrlandmark/common.hpp"

namespace fs = std::filesystem;

namespace {
fs::path temp_dir() {
  fs::path d = fs::temp_directory_path() / ("qrl_common_" + std::to_string(::getpid()));
  fs::create_directories(d);
  return d;
}
size_t count_files(const fs::path& d) {
  size_t n = 0;
  for ([[maybe_unused]] auto& e : fs::directory_iterator(d)) ++n;
  return n;
}
}  // namespace

TEST(AtomicFile, WritesAndReplaces) {
  fs::path d = temp_dir();
  fs::path f = d / "a.txt";
  qrl::write_file_atomic(f, "first");
  EXPECT_EQ(qrl::read_file(f), "first");
  qrl::write_file_atomic(f, "second");
  EXPECT_EQ(qrl::read_file(f), "second");
  EXPECT_EQ(count_files(d), 1u);
  fs::remove_all(d);
}

TEST(AtomicFile, FailedWriterLeavesOldFileAndNoTemp) {
  fs::path d = temp_dir();
  fs::path f = d / "b.txt";
  qrl::write_file_atomic(f, "old");
  EXPECT_THROW(qrl::write_file_atomic_with(f,
                                           [](const fs::path& tmp) {
                                             qrl::write_file_atomic(tmp, "partial");
                                             throw qrl::Error("boom");
                                           }),
               qrl::Error);
  EXPECT_EQ(qrl::read_file(f), "old");
  EXPECT_EQ(count_files(d), 1u);
  fs::remove_all(d);
}

TEST(AtomicFile, KilledWriterLeavesOldFileIntact) {
  fs::path d = temp_dir();
  fs::path f = d / "c.txt";
  qrl::write_file_atomic(f, "old content");
  pid_t pid = ::fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    // Child: starts writing, dies mid-way (no destructors, no clean-up).
    qrl::write_file_atomic_with(f, [](const fs::path& tmp) {
      FILE* out = std::fopen(tmp.c_str(), "w");
      std::fputs("half", out);
      std::fflush(out);
      ::_exit(9);
    });
    ::_exit(0);
  }
  int status = 0;
  ::waitpid(pid, &status, 0);
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 9);
  EXPECT_EQ(qrl::read_file(f), "old content");
  fs::remove_all(d);
}

TEST(AtomicFile, MissingFolderIsANamedError) {
  try {
    qrl::write_file_atomic("/nonexistent-folder-qrl/x.txt", "x");
    FAIL();
  } catch (const qrl::Error& e) {
    EXPECT_NE(std::string(e.what()).find("nonexistent-folder-qrl"), std::string::npos);
  }
  EXPECT_THROW(qrl::read_file("/nonexistent-folder-qrl/x.txt"), qrl::Error);
}
