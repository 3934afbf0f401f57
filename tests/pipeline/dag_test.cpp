// StageGraph: validation messages, and the edges that program order gives (read after write,
// write after read, write after write, in-place updates).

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

TEST(StageGraph, DiamondEdges) {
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
  EXPECT_THAT(graph.writers("y"), ElementsAre(1));
  EXPECT_THAT(graph.writers("scan"), ElementsAre());  // an input no stage writes
  EXPECT_THAT(graph.writers("nothing"), ElementsAre());
  EXPECT_THAT(graph.read_sources(3), ElementsAre(ElementsAre(1), ElementsAre(2)));
  EXPECT_THAT(graph.read_sources(0), ElementsAre(ElementsAre()));  // the run's scan
  EXPECT_EQ(graph.find("c"), 2u);
  EXPECT_EQ(graph.find("e"), std::nullopt);
  EXPECT_THAT(graph.buffers(), ElementsAre("out", "scan", "x", "y", "z"));
}

TEST(StageGraph, IndependentStagesHaveNoEdges) {
  Declared c("c", {}, {"c"}), a("a", {}, {"a"}), b("b", {}, {"b"});
  const StageGraph graph({&c, &a, &b});
  for (std::size_t i = 0; i < graph.size(); ++i) {
    EXPECT_THAT(graph.predecessors(i), ElementsAre());
    EXPECT_THAT(graph.successors(i), ElementsAre());
  }
}

TEST(StageGraph, InPlaceUpdateSeesTheEarlierValueAndLaterReadersSeeItsOwn) {
  // integrate reads and writes "model" (in place); mesh, inserted after it, meshes the updated
  // model; stats, inserted before it, sees the model from the start of the run.
  Declared registration("register", {"scan"}, {"cloud"});
  Declared stats("stats", {"model"}, {"stats"});
  Declared integrate("integrate", {"cloud", "model"}, {"model"});
  Declared mesh("mesh", {"model"}, {"mesh"});
  const StageGraph graph({&registration, &stats, &integrate, &mesh}, {"scan", "model"});
  EXPECT_THAT(graph.writers("model"), ElementsAre(2));
  EXPECT_THAT(graph.read_sources(1), ElementsAre(ElementsAre()));  // the run's starting model
  // integrate waits for register (its cloud) and for stats (which must see the model first).
  EXPECT_THAT(graph.predecessors(2), ElementsAre(0, 1));  // and no edge to itself
  EXPECT_THAT(graph.predecessors(3), ElementsAre(2));
}

TEST(StageGraph, WritersOfOneBufferApplyInInsertionOrder) {
  // targets rewrites the target set, attempts updates it in place, nbv reads the result;
  // plan, inserted first, reads the set from the start of the run.
  Declared plan("plan", {"targets"}, {"plan"});
  Declared targets("targets", {"scan"}, {"targets"});
  Declared attempts("attempts", {"plan", "targets"}, {"targets"});
  Declared nbv("nbv", {"targets"}, {"views"});
  const StageGraph graph({&plan, &targets, &attempts, &nbv}, {"scan", "targets"});
  EXPECT_THAT(graph.writers("targets"), ElementsAre(1, 2));
  EXPECT_THAT(graph.predecessors(1), ElementsAre(0));     // write after plan's read
  EXPECT_THAT(graph.predecessors(2), ElementsAre(0, 1));  // its plan; write after write
  EXPECT_THAT(graph.predecessors(3), ElementsAre(2));     // the last writer before it
  EXPECT_THAT(graph.read_sources(2), ElementsAre(ElementsAre(0), ElementsAre(1)));
  EXPECT_THAT(graph.read_sources(3), ElementsAre(ElementsAre(1, 2)));
}

TEST(StageGraph, EveryEdgeRunsForwardInInsertionOrder) {
  // A reader inserted before the writer of what it reads sees the run's starting value: the
  // writer waits for it (no cycle is possible, whatever the declarations).
  Declared registration("register", {"scan", "model"}, {"X_WS"});
  Declared integrate("integrate", {"X_WS"}, {"model"});
  const StageGraph graph({&registration, &integrate}, {"scan", "model"});
  EXPECT_THAT(graph.predecessors(1), ElementsAre(0));
  EXPECT_THAT(graph.successors(0), ElementsAre(1));
  Declared tail("tail", {"c"}, {});
  Declared c("c", {"b"}, {"c"});
  Declared source("source", {}, {"s"});
  Declared a("a", {"s", "c"}, {"a"});
  Declared b("b", {"a"}, {"b"});
  const StageGraph longer({&tail, &c, &source, &a, &b}, {"b", "c"});
  for (std::size_t i = 0; i < longer.size(); ++i)
    for (std::size_t p : longer.predecessors(i)) EXPECT_LT(p, i);
  EXPECT_THAT(longer.predecessors(1), ElementsAre(0));     // tail read c's starting value
  EXPECT_THAT(longer.predecessors(3), ElementsAre(1, 2));  // c's new value, s
  EXPECT_THAT(longer.predecessors(4), ElementsAre(1, 3));  // c read b's starting value; a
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
}

TEST(StageGraph, ReadBeforeAnyWriter) {
  Declared targets("targets", {"map"}, {"target_set"});
  Declared nbv("nbv", {"targets"}, {"view"});
  EXPECT_THAT(construction_error({&targets, &nbv}, {"map"}),
              MatchesRegex("stage 'nbv' reads 'targets' before any stage writes it, and it is "
                           "not an input"));
  // The same buffer given as an input is fine.
  EXPECT_EQ(construction_error({&targets, &nbv}, {"map", "targets"}), "");
  // So is a read that a later stage's write follows, when the buffer is an input: the value
  // carried from the previous run.
  Declared plan("plan", {"map"}, {"plan"});
  Declared update("map_update", {"plan", "map"}, {"map"});
  EXPECT_THAT(construction_error({&plan, &update}, {}),
              MatchesRegex("stage 'plan' reads 'map' before any stage writes it.*"));
  EXPECT_EQ(construction_error({&plan, &update}, {"map"}), "");
}

TEST(StageGraph, OptionalReadsAreNotRequired) {
  class Join final : public Stage {
   public:
    explicit Join(std::vector<std::string> optional) : optional_(std::move(optional)) {}
    std::string name() const override { return "join"; }
    std::vector<std::string> reads() const override { return {"a", "b"}; }
    std::vector<std::string> optional_reads() const override { return optional_; }
    std::vector<std::string> writes() const override { return {"c"}; }
    void run(BufferStore&) override {}

   private:
    std::vector<std::string> optional_;
  };
  Declared a("write_a", {}, {"a"}), b("write_b", {}, {"b"});
  Join join({"b"});
  const StageGraph graph({&a, &b, &join});
  EXPECT_THAT(graph.read_sources(2), ElementsAre(ElementsAre(0), ElementsAre(1)));
  EXPECT_THAT(graph.required_sources(2), ElementsAre(ElementsAre(0)));
  EXPECT_THAT(graph.predecessors(2), ElementsAre(0, 1));  // it still waits for both
  Join wrong({"x"});
  EXPECT_EQ(construction_error({&a, &b, &wrong}),
            "stage 'join' declares 'x' an optional read, but does not read it");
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
  store.emplace(BufferKey<int>{"x"}, 0);
  EXPECT_THAT(graph.missing_buffers(store), ElementsAre("scan"));
  store.emplace(BufferKey<int>{"scan"}, 0);
  EXPECT_TRUE(graph.missing_buffers(store).empty());
}

}  // namespace
}  // namespace insitu
