// Unit tests for the pbrt tokenizer: token kinds, 1-based line:col of each
// token's first character, comments, escapes and unterminated strings.
#include "scene/tokenizer.h"

#include <doctest/doctest.h>

using tof::scene_detail::Token;
using tof::scene_detail::Tokenizer;
using K = Token::Kind;

namespace {
std::vector<Token> all(const std::string& text) {
  Tokenizer t(text, std::make_shared<const std::string>("t.pbrt"));
  std::vector<Token> out;
  for (Token k = t.next(); k.kind != K::End; k = t.next()) out.push_back(k);
  return out;
}
}  // namespace

TEST_CASE("the tokenizer splits words, strings and brackets with their locations") {
  auto t = all("Shape \"sphere\"\n  \"float radius\" [1.5]");
  REQUIRE(t.size() == 6);
  CHECK(t[0].kind == K::Word);
  CHECK(t[0].text == "Shape");
  CHECK(t[0].loc.line == 1);
  CHECK(t[0].loc.col == 1);
  CHECK(t[1].kind == K::String);
  CHECK(t[1].text == "sphere");
  CHECK(t[1].loc.col == 7);
  CHECK(t[2].text == "float radius");
  CHECK(t[2].loc.line == 2);
  CHECK(t[2].loc.col == 3);
  CHECK(t[3].kind == K::LBracket);
  CHECK(t[3].loc.col == 18);
  CHECK(t[4].kind == K::Word);
  CHECK(t[4].text == "1.5");
  CHECK(t[4].loc.col == 19);
  CHECK(t[5].kind == K::RBracket);
  CHECK(t[5].loc.str() == "t.pbrt:2:22");
}

TEST_CASE("brackets end a bare word without whitespace") {
  auto t = all("[1 2]");
  REQUIRE(t.size() == 4);
  CHECK(t[1].text == "1");
  CHECK(t[2].text == "2");
  CHECK(t[3].kind == K::RBracket);
}

TEST_CASE("comments run to the end of the line and may follow a token") {
  auto t = all("# header\nWorldBegin# trailing\n  # indented\nWorldEnd");
  REQUIRE(t.size() == 2);
  CHECK(t[0].text == "WorldBegin");
  CHECK(t[1].text == "WorldEnd");
  CHECK(t[1].loc.line == 4);
}

TEST_CASE("a hash inside a string is not a comment") {
  auto t = all("\"a # b\"");
  REQUIRE(t.size() == 1);
  CHECK(t[0].text == "a # b");
}

TEST_CASE("escapes in strings are decoded") {
  auto t = all(R"("a\"b\\c\n")");
  REQUIRE(t.size() == 1);
  CHECK(t[0].text == "a\"b\\c\n");
}

TEST_CASE("an unterminated string is an error at its opening quote") {
  try {
    all("Shape\n   \"sphere");
    FAIL("no error");
  } catch (const tof::SceneError& e) {
    CHECK(std::string(e.what()) == "t.pbrt:2:4: error: unterminated string");
    CHECK(e.loc().line == 2);
    CHECK(e.loc().col == 4);
  }
}

TEST_CASE("a string may not span lines") {
  CHECK_THROWS_AS(all("\"abc\ndef\""), tof::SceneError);
}

TEST_CASE("a backslash at the end of the input leaves the string unterminated") {
  CHECK_THROWS_WITH(all("\"abc\\"), "t.pbrt:1:1: error: unterminated string");
}

TEST_CASE("tabs and carriage returns are whitespace and tabs count as one column") {
  auto t = all("\tA\r\n\t\tB");
  REQUIRE(t.size() == 2);
  CHECK(t[0].loc.col == 2);
  CHECK(t[1].loc.line == 2);
  CHECK(t[1].loc.col == 3);
}

TEST_CASE("the end location is just after the last byte") {
  Tokenizer a("WorldEnd\n", std::make_shared<const std::string>("a"));
  CHECK(a.end_loc().str() == "a:2:1");
  Tokenizer b("WorldEnd", std::make_shared<const std::string>("b"));
  CHECK(b.end_loc().str() == "b:1:9");
}

TEST_CASE("peek returns the next token without consuming it") {
  Tokenizer t("A B", std::make_shared<const std::string>("p"));
  CHECK(t.peek().text == "A");
  CHECK(t.peek().text == "A");
  CHECK(t.next().text == "A");
  CHECK(t.next().text == "B");
  CHECK(t.next().kind == K::End);
  CHECK(t.next().kind == K::End);
}

TEST_CASE("arbitrary bytes become words") {
  std::string bytes("\x01\x02\xff\x00z", 5);
  auto t = all(bytes);
  REQUIRE(t.size() == 1);
  CHECK(t[0].text.size() == 5);
}

TEST_CASE("messages quote strings with control bytes escaped and long ones cut") {
  CHECK(tof::scene_detail::qstr("a\"b") == "\"a\\\"b\"");
  CHECK(tof::scene_detail::qstr(std::string("\x01", 1)) == "\"\\x01\"");
  CHECK(tof::scene_detail::qstr(std::string(100, 'x')).size() < 80);
}
