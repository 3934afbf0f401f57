// StageGraph: validation messages, edges, in-place updates and the deterministic order.

#include "pipeline/dag.h"

#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

namespace insitu {
namespace {

using ::testing::ElementsAre;
using ::testing::MatchesRegex;

// A stage that only declares buffers; the graph never runs it.
class Declared final : public Stage {
 public:
  Declared(std::string name, std::vector<std::string> reads, std::vector<std::string> writes)
      : name_(std::move(name)), reads_(std::move(reads)), writes_(std::move(writes)) {}
  std::string name() const override { return name_; }
  std::vector<std::string> reads() const override { return reads_; }
  std::vector<std::string> writes() const override { return writes_; }
  void run(BufferStore&) override {}

 private:
  std::string name_;
  std::vector<std::string> reads_, writes_;
};

// Builds a graph and returns the invalid_argument message it threw ("" if none).
std::string construction_error(const std::vector<Stage*>& stages,
                               std::set<std::string> inputs = {}) {
  try {
    StageGraph graph(stages, std::move(inputs));
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "";
}

TEST(StageGraph, DiamondEdgesAndOrder) {
  Declared a("a", {"scan"}, {"x"});
  Declared b("b", {"x"}, {"y"});
  Declared c("c", {"x"}, {"z"});
  Declared d("d", {"y", "z"}, {"out"});
  const StageGraph graph({&a, &b, &c, &d}, {"scan"});

  ASSERT_EQ(graph.size(), 4u);
  EXPECT_THAT(graph.predecessors(0), ElementsAre());
  EXPECT_THAT(graph.predecessors(1), ElementsAre(0));
  EXPECT_THAT(graph.predecessors(2), ElementsAre(0));
  EXPECT_THAT(graph.predecessors(3), ElementsAre(1, 2));
  EXPECT_THAT(graph.successors(0), ElementsAre(1, 2));
  EXPECT_THAT(graph.successors(3), ElementsAre());
  EXPECT_THAT(graph.topological_order(), ElementsAre(0, 1, 2, 3));
  EXPECT_EQ(graph.writer("y"), 1u);
  EXPECT_EQ(graph.writer("scan"), std::nullopt);  // an input has no writer stage
  EXPECT_EQ(graph.writer("nothing"), std::nullopt);
  EXPECT_EQ(graph.find("c"), 2u);
  EXPECT_EQ(graph.find("e"), std::nullopt);
  EXPECT_THAT(graph.buffers(), ElementsAre("out", "scan", "x", "y", "z"));
}

TEST(StageGraph, TiesGoToTheEarliestInsertedStage) {
  // Inserted out of dependency order: "late" is a source inserted last, "mid" needs "first".
  Declared mid("mid", {"f"}, {"m"});
  Declared first("first", {}, {"f"});
  Declared other("other", {}, {"o"});
  Declared sink("sink", {"m", "o"}, {});
  Declared late("late", {}, {"l"});
  const StageGraph graph({&mid, &first, &other, &sink, &late});
  // Ready at start: first(1), other(2), late(4). Take 1 -> mid(0) becomes ready and is the
  // earliest; then other(2) -> sink(3) ready; then sink(3) before late(4).
  EXPECT_THAT(graph.topological_order(), ElementsAre(1, 0, 2, 3, 4));
}

TEST(StageGraph, IndependentStagesKeepInsertionOrder) {
  Declared c("c", {}, {"c"}), a("a", {}, {"a"}), b("b", {}, {"b"});
  EXPECT_THAT(StageGraph({&c, &a, &b}).topological_order(), ElementsAre(0, 1, 2));
  EXPECT_THAT(StageGraph({&b, &c, &a}).topological_order(), ElementsAre(0, 1, 2));
}

TEST(StageGraph, InPlaceUpdateIsTheWriterAndReadersComeAfter) {
  // integrate reads and writes "model" (in-place); mesh, inserted first, reads the model and
  // must run after integrate.
  Declared mesh("mesh", {"model"}, {"mesh"});
  Declared integrate("integrate", {"cloud", "model"}, {"model"});
  Declared registration("register", {"scan"}, {"cloud"});
  const StageGraph graph({&mesh, &integrate, &registration}, {"scan"});
  EXPECT_EQ(graph.writer("model"), 1u);
  EXPECT_THAT(graph.predecessors(1), ElementsAre(2));  // no edge from integrate to itself
  EXPECT_THAT(graph.predecessors(0), ElementsAre(1));
  EXPECT_THAT(graph.topological_order(), ElementsAre(2, 1, 0));
}

TEST(StageGraph, DuplicateDeclarationsCountOnce) {
  Declared a("a", {}, {"x", "x"});
  Declared b("b", {"x", "x"}, {});
  const StageGraph graph({&a, &b});
  EXPECT_THAT(graph.writes(0), ElementsAre("x"));
  EXPECT_THAT(graph.reads(1), ElementsAre("x"));
  EXPECT_THAT(graph.predecessors(1), ElementsAre(0));
}

TEST(StageGraph, EmptyGraph) {
  const StageGraph graph({});
  EXPECT_EQ(graph.size(), 0u);
  EXPECT_TRUE(graph.topological_order().empty());
}

TEST(StageGraph, CycleNamesItsStages) {
  Declared registration("register", {"scan", "model"}, {"X_WS"});
  Declared integrate("integrate", {"X_WS"}, {"model"});
  EXPECT_THAT(construction_error({&registration, &integrate}, {"scan"}),
              MatchesRegex("cycle: register -> integrate -> register .*"));
  EXPECT_EQ(construction_error({&registration, &integrate}, {"scan"}),
            "cycle: register -> integrate -> register (through 'X_WS', 'model')");
}

TEST(StageGraph, LongerCycleStartsAtItsEarliestInsertedStage) {
  // Stages off the cycle (source, tail) must not appear in the message.
  Declared tail("tail", {"c"}, {});
  Declared c("c", {"b"}, {"c"});
  Declared source("source", {}, {"s"});
  Declared a("a", {"s", "c"}, {"a"});
  Declared b("b", {"a"}, {"b"});
  EXPECT_EQ(construction_error({&tail, &c, &source, &a, &b}),
            "cycle: c -> a -> b -> c (through 'c', 'a', 'b')");
}

TEST(StageGraph, TwoWritersOfOneBuffer) {
  Declared integrate("integrate", {}, {"model"});
  Declared mesh("mesh", {}, {"mesh", "model"});
  EXPECT_THAT(construction_error({&integrate, &mesh}),
              MatchesRegex("buffer 'model' has two writers: integrate and mesh"));
}

TEST(StageGraph, ReadWithoutWriter) {
  Declared targets("targets", {"map"}, {"target_set"});
  Declared nbv("nbv", {"targets"}, {"view"});
  EXPECT_THAT(construction_error({&targets, &nbv}, {"map"}),
              MatchesRegex("stage 'nbv' reads 'targets', which no stage writes and is not an "
                           "input"));
  // The same buffer given as an input is fine.
  EXPECT_EQ(construction_error({&targets, &nbv}, {"map", "targets"}), "");
}

TEST(StageGraph, StageMayNotWriteAnInput) {
  Declared registration("register", {"scan"}, {"scan"});
  EXPECT_THAT(construction_error({&registration}, {"scan"}),
              MatchesRegex("buffer 'scan' is an input, so no stage may write it, but stage "
                           "'register' does"));
}

TEST(StageGraph, BadStageList) {
  Declared a("a", {}, {"x"}), a2("a", {}, {"y"}), unnamed("", {}, {}),
      blank("blank", {""}, {});
  EXPECT_EQ(construction_error({&a, nullptr}), "stage 1 is null");
  EXPECT_EQ(construction_error({&a, &a2}), "two stages are named 'a' (stages 0 and 1)");
  EXPECT_EQ(construction_error({&unnamed}), "stage 0 has an empty name");
  EXPECT_EQ(construction_error({&blank}), "stage 'blank' declares a buffer with an empty name");
}

TEST(StageGraph, MissingBuffers) {
  Declared a("a", {"scan"}, {"x"});
  const StageGraph graph({&a}, {"scan"});
  BufferStore store;
  store.emplace<int>("x", 0);
  EXPECT_THAT(graph.missing_buffers(store), ElementsAre("scan"));
  store.emplace<int>("scan", 0);
  EXPECT_TRUE(graph.missing_buffers(store).empty());
}

}  // namespace
}  // namespace insitu
