// Property tests: random valid payloads round-trip exactly; random and mutated bytes never make the
// parser throw, and whatever it accepts is canonical (re-encodes to the very same bytes).
#include <gtest/gtest.h>

#include "payload/fixtures.hpp"

namespace qrl::payload {
namespace {

using test::uniform;

TEST(PayloadProperty, RandomObjectsRoundTripExactly) {
  std::mt19937 rng(20130601);
  for (int i = 0; i < 1000; ++i) {
    const ObjectLandmark o = test::random_object(rng);
    const Result<Encoded> enc = encode(o);
    ASSERT_TRUE(enc) << i << ": " << enc.error.to_string();
    ASSERT_EQ(enc.value->text.size(), kObjectPayloadBytes);
    EXPECT_TRUE(enc.value->warnings.empty());
    const Result<Payload> back = parse(enc.value->text);  // struct -> text -> struct
    ASSERT_TRUE(back) << i << ": " << back.error.to_string() << "\n" << enc.value->text;
    ASSERT_EQ(std::get<ObjectLandmark>(*back.value), o) << enc.value->text;
    EXPECT_EQ(encode(*back.value).value->text, enc.value->text);  // text -> struct -> text
  }
}

TEST(PayloadProperty, RandomNavigationsRoundTripExactly) {
  std::mt19937 rng(20130602);
  std::size_t items = 0, placements = 0;
  for (int i = 0; i < 1000; ++i) {
    const NavigationLandmark n = test::random_navigation(rng);
    const Result<Encoded> enc = encode(n);
    ASSERT_TRUE(enc) << i << ": " << enc.error.to_string();
    ASSERT_EQ(enc.value->text.size(), kNavHeaderBytes + n.items.size() * kNavItemBytes + kEndMarkerBytes);
    ASSERT_LE(enc.value->text.size(), kMaxPayloadBytes);
    const Result<Payload> back = parse(enc.value->text);
    ASSERT_TRUE(back) << i << ": " << back.error.to_string() << "\n" << enc.value->text;
    ASSERT_EQ(std::get<NavigationLandmark>(*back.value), n) << enc.value->text;
    EXPECT_EQ(encode(*back.value).value->text, enc.value->text);
    items += n.items.size();
    for (const NavItem& it : n.items) placements += it.kind == 'P';
  }
  EXPECT_GT(items, 3000u);  // the generator really exercises items and placements
  EXPECT_GT(placements, 200u);
}

TEST(PayloadProperty, LongNamesComeBackAbbreviated) {
  std::mt19937 rng(7);
  for (int i = 0; i < 300; ++i) {
    ObjectLandmark o = test::random_object(rng);
    o.name = test::random_word(rng, 9, 30);
    o.room = test::random_word(rng, 9, 30);
    const Result<Encoded> enc = encode(o);
    ASSERT_TRUE(enc) << enc.error.to_string();
    EXPECT_EQ(enc.value->warnings.size(), 2u);
    const auto back = parse_object(enc.value->text);
    ASSERT_TRUE(back) << back.error.to_string() << "\n" << enc.value->text;
    EXPECT_EQ(back.value->name, abbreviate(o.name));
    EXPECT_EQ(back.value->room, abbreviate(o.room));
    EXPECT_FALSE(back.value->name.empty());
  }
}

// The fuzz oracle: no exception; a rejection names a field and an offset inside the text (or its
// end); an acceptance is canonical.
void check_input(const std::string& text, int& accepted, int& rejected) {
  Result<Payload> r;
  try {
    r = parse(text);
    (void)parse_object(text);
    (void)parse_navigation(text);
  } catch (...) {
    FAIL() << "parse threw on " << testing::PrintToString(text);
  }
  if (r) {
    ++accepted;
    const Result<Encoded> enc = encode(*r.value);
    ASSERT_TRUE(enc) << "accepted but does not encode: " << testing::PrintToString(text);
    ASSERT_EQ(enc.value->text, text) << "accepted a non-canonical text";
  } else {
    ++rejected;
    ASSERT_FALSE(r.error.field.empty()) << testing::PrintToString(text);
    ASSERT_FALSE(r.error.message.empty()) << testing::PrintToString(text);
    ASSERT_LE(r.error.offset, text.size()) << r.error.to_string();
  }
}

std::string mutate(std::string t, std::mt19937& rng) {
  static constexpr std::string_view kAlphabet = "0123456789 ,*:wdPbWDQxyO_-\n\xC3\x7F";
  auto byte = [&] {
    return uniform(rng, 0, 3) == 0
               ? static_cast<char>(uniform(rng, 0, 255))
               : kAlphabet[static_cast<std::size_t>(uniform(rng, 0, int(kAlphabet.size()) - 1))];
  };
  const int edits = uniform(rng, 1, 3);
  for (int e = 0; e < edits; ++e) {
    const std::size_t at = t.empty() ? 0 : static_cast<std::size_t>(uniform(rng, 0, int(t.size()) - 1));
    switch (uniform(rng, 0, 5)) {
      case 0:
        if (!t.empty()) t[at] = byte();
        break;
      case 1:
        t.insert(at, 1, byte());
        break;
      case 2:
        if (!t.empty()) t.erase(at, 1);
        break;
      case 3:
        t.resize(at);  // truncate
        break;
      case 4:  // duplicate a chunk (e.g. a whole item)
        t.insert(at, t.substr(at, static_cast<std::size_t>(uniform(rng, 1, 25))));
        break;
      default:
        if (!t.empty()) t[at] = static_cast<char>('0' + uniform(rng, 0, 9));  // often still valid
        break;
    }
  }
  return t;
}

TEST(PayloadProperty, FuzzNeverThrowsAndAcceptsOnlyCanonicalText) {
  std::mt19937 rng(424242);
  int accepted = 0, rejected = 0;
  for (int i = 0; i < 10000; ++i) {  // random bytes, sometimes behind a valid start marker
    std::string t(static_cast<std::size_t>(uniform(rng, 0, 240)), '\0');
    for (char& c : t) c = static_cast<char>(uniform(rng, 0, 255));
    if (i % 3 == 1) t = "Ob_Mark:" + t;
    if (i % 3 == 2) t = "xy:" + t;
    check_input(t, accepted, rejected);
    if (HasFatalFailure()) return;
  }
  int mutated_accepted = 0;
  for (int i = 0; i < 10000; ++i) {  // mutations of valid payloads
    const std::string valid = i % 2 == 0 ? encode(test::random_object(rng)).value->text
                                         : encode(test::random_navigation(rng)).value->text;
    const int before = accepted;
    check_input(mutate(valid, rng), accepted, rejected);
    if (HasFatalFailure()) return;
    mutated_accepted += accepted - before;
  }
  // Both outcomes were exercised: the mutations are not all trivially rejected.
  EXPECT_GT(mutated_accepted, 100);
  EXPECT_GT(rejected, 15000);
}

TEST(PayloadProperty, SpecParsersNeverThrowOnRandomInput) {
  std::mt19937 rng(99);
  static constexpr std::string_view kAlphabet = "0123456789x:,wdPbQ -";
  for (int i = 0; i < 5000; ++i) {
    std::string s(static_cast<std::size_t>(uniform(rng, 0, 20)), ' ');
    for (char& c : s) c = kAlphabet[static_cast<std::size_t>(uniform(rng, 0, int(kAlphabet.size()) - 1))];
    try {
      const auto size = parse_size_spec(s);
      const auto room = parse_room_spec(s);
      const auto item = parse_item_spec(s);
      EXPECT_TRUE(item || item.error.offset <= s.size()) << s;
      EXPECT_TRUE(size || size.error.offset <= s.size()) << s;
      EXPECT_TRUE(room || room.error.offset <= s.size()) << s;
    } catch (...) {
      FAIL() << "spec parser threw on '" << s << "'";
    }
  }
}

}  // namespace
}  // namespace qrl::payload
