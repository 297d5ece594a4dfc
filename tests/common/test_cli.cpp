// The command-line grammar of every program (services/common cli.h): both value forms, switches,
// numbers with their ranges, positionals, --help / --version, and the errors.
#include <catch2/catch.hpp>

#include <sstream>
#include <string>
#include <vector>

#include "reflex/service/cli.h"

using reflex::cli::Parser;
using reflex::cli::UsageError;

namespace {

struct Flags {
  std::string out;
  std::vector<std::string> sets;
  double rate = 1.0;
  long long n = 3;
  bool force = false;
  std::vector<std::string> words;
};

Parser parser(Flags& f, bool words = false) {
  Parser p("reflex-x", "What it does.");
  p.text("out", "FILE", "the output", &f.out)
      .list("set", "KEY=VALUE", "an override", &f.sets)
      .number("rate", "HZ", "a rate", &f.rate, 0.0, 10.0)
      .integer("n", "N", "a count", &f.n, 1, 5)
      .option("force", "overwrite", &f.force);
  if (words) p.positional("COMMAND", [&f](const std::string& w) { f.words.push_back(w); });
  return p;
}

Parser::Outcome run(const Parser& p, std::vector<const char*> args, std::string* out = nullptr) {
  args.insert(args.begin(), "reflex-x");
  std::ostringstream os;
  const auto r = p.parse(static_cast<int>(args.size()), args.data(), os);
  if (out) *out = os.str();
  return r;
}

}  // namespace

TEST_CASE("cli: --flag value and --flag=value give the same result", "[cli]") {
  Flags a, b;
  REQUIRE(run(parser(a), {"--out", "x.log", "--rate", "2.5", "--n", "4", "--set", "k=v", "--force"}) ==
          Parser::Outcome::kRun);
  REQUIRE(run(parser(b), {"--out=x.log", "--rate=2.5", "--n=4", "--set=k=v", "--force"}) ==
          Parser::Outcome::kRun);
  for (const Flags* f : {&a, &b}) {
    CHECK(f->out == "x.log");
    CHECK(f->rate == 2.5);
    CHECK(f->n == 4);
    CHECK(f->sets == std::vector<std::string>{"k=v"});  // the value keeps its own '='
    CHECK(f->force);
  }
}

TEST_CASE("cli: repeated flags, values that start with a dash, positionals", "[cli]") {
  Flags f;
  run(parser(f, true), {"derive", "--set", "a=1", "--out", "-", "--set=b=2", "--out", "y", "more"});
  CHECK(f.sets == std::vector<std::string>{"a=1", "b=2"});
  CHECK(f.out == "y");  // the last one counts
  CHECK(f.words == std::vector<std::string>{"derive", "more"});
  Flags g;
  run(parser(g), {"--out", "-x"});
  CHECK(g.out == "-x");
  CHECK_FALSE(g.force);
  CHECK(g.rate == 1.0);  // defaults stay
}

TEST_CASE("cli: bad command lines are usage errors naming the flag", "[cli]") {
  Flags f;
  const Parser p = parser(f);
  auto message = [&](std::vector<const char*> args) {
    try {
      run(p, std::move(args));
    } catch (const UsageError& e) {
      return std::string(e.what());
    }
    return std::string("(no error)");
  };
  CHECK(message({"--nope"}) == "unknown flag '--nope'");
  CHECK(message({"--nope=1"}) == "unknown flag '--nope'");
  CHECK(message({"--out"}) == "flag --out needs a value");
  CHECK(message({"--force=yes"}) == "flag --force takes no value, got 'yes'");
  CHECK(message({"--rate", "fast"}) == "--rate 'fast': expected a number in [0, 10]");
  CHECK(message({"--rate=11"}) == "--rate '11': expected a number in [0, 10]");
  CHECK(message({"--rate", "nan"}) == "--rate 'nan': expected a number in [0, 10]");
  CHECK(message({"--n", "2.5"}) == "--n '2.5': expected a whole number in [1, 5]");
  CHECK(message({"--n=0"}) == "--n '0': expected a whole number in [1, 5]");
  CHECK(message({"word"}) == "unexpected argument 'word'");
}

TEST_CASE("cli: --help lists every flag and the exit codes; --version", "[cli]") {
  Flags f;
  std::string out;
  CHECK(run(parser(f), {"--out", "x", "--help"}, &out) == Parser::Outcome::kDone);
  CHECK(out.rfind("Usage: reflex-x [options]\n\nWhat it does.\n", 0) == 0);
  for (const char* s : {"--out FILE", "--set KEY=VALUE", "--rate HZ", "--n N", "--force", "--version",
                        "--flag VALUE and --flag=VALUE alike"})
    CHECK(out.find(s) != std::string::npos);
  CHECK(out.find(reflex::cli::exit_code_help()) != std::string::npos);
  CHECK(reflex::cli::exit_code_help().find("  2  refused before any work") != std::string::npos);
  CHECK(run(parser(f), {"-h"}, &out) == Parser::Outcome::kDone);
  CHECK(run(parser(f), {"--version"}, &out) == Parser::Outcome::kDone);
  CHECK(out == std::string("reflex-x ") + reflex::cli::version_string() + "\n");
  Parser sub("reflex-y", "A sub-command.", "imu");
  CHECK(sub.usage().rfind("Usage: reflex-y imu [options]", 0) == 0);
}
