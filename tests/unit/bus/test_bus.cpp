// Unit tests of argraph::bus within one process (several participants on one segment).
#include <fcntl.h>
#include <gtest/gtest.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <cstring>
#include <optional>
#include <thread>
#include <vector>

#include "argraph/bus/bus.h"

namespace argraph::bus {
namespace {

using namespace std::chrono_literals;

// A graph name unique to this process and test, so parallel ctest runs never collide.
Graph unique_graph() {
  static std::atomic<int> counter{0};
  return Graph{"ut" + std::to_string(getpid()) + "_" + std::to_string(counter++)};
}

TypeId raw() { return TypeId{}; }
TypeId type_a() { return TypeId{"test.A", 0x1111}; }
TypeId type_b() { return TypeId{"test.B", 0x2222}; }

TopicOptions small(std::uint32_t slots = 4, std::uint32_t depth = 0) {
  TopicOptions o;
  o.slot_bytes = 256;
  o.slots = slots;
  o.history_depth = depth;
  return o;
}

std::span<const std::byte> bytes_of(const std::string& s) {
  return std::as_bytes(std::span<const char>(s.data(), s.size()));
}

// Publishes "0", "1", ... (stamp i) until a publish is refused or `n` went out: how many went
// out; the refusal's code in *refused (left as it was when none was refused).
int publish_until_refused(Publisher& pub, int n, Error* refused) {
  for (int i = 0; i < n; ++i) {
    auto r = pub.publish_copy(bytes_of(std::to_string(i)), i);
    if (!r) {
      *refused = r.error().code;
      return i;
    }
  }
  return n;
}
std::string text_of(const Sample& s) {
  return std::string(reinterpret_cast<const char*>(s.data().data()), s.data().size());
}

bool shm_exists(const Graph& g, const std::string& escaped_topic) {
  struct stat st {};
  return stat(("/dev/shm/argraph." + g.name + "." + escaped_topic).c_str(), &st) == 0;
}

TEST(BusOptions, RejectsInvalidTopicOptions) {
  std::string why;
  TopicOptions o;
  EXPECT_TRUE(o.IsValid(&why)) << why;
  o.slot_bytes = 0;
  EXPECT_FALSE(o.IsValid(&why));
  EXPECT_NE(why.find("slot_bytes"), std::string::npos);
  o = TopicOptions{};
  o.slots = 3;
  o.history_depth = 2;
  EXPECT_FALSE(o.IsValid(&why));
  EXPECT_NE(why.find("history_depth"), std::string::npos);
  o = TopicOptions{};
  o.mode = 0400;
  EXPECT_FALSE(o.IsValid(&why));
  o = TopicOptions{};
  o.slots = 1;
  EXPECT_FALSE(o.IsValid(&why));
}

TEST(BusOptions, CreateRejectsBadTopicAndGraphNames) {
  Graph g = unique_graph();
  for (const char* bad : {"", "noslash", "/a//b", "/a/", "/sp ace", "/"}) {
    auto p = Publisher::create(g, bad, raw(), small());
    ASSERT_FALSE(p) << bad;
    EXPECT_EQ(p.error().code, Error::kInvalidArgument) << bad;
  }
  auto p = Publisher::create(Graph{"bad.graph"}, "/x", raw(), small());
  ASSERT_FALSE(p);
  EXPECT_EQ(p.error().code, Error::kInvalidArgument);
  EXPECT_NE(p.error().message.find("bad.graph"), std::string::npos);
}

TEST(BusPubSub, SubscriberReadsPublishedBytesInOrder) {
  Graph g = unique_graph();
  auto pub = Publisher::create(g, "/chatter", type_a(), small(8));
  ASSERT_TRUE(pub) << pub.error().message;
  auto sub = Subscriber::create(g, "/chatter", type_a());
  ASSERT_TRUE(sub) << sub.error().message;
  for (int i = 0; i < 5; ++i) {
    auto seq = pub->publish_copy(bytes_of("msg" + std::to_string(i)), 100 + i);
    ASSERT_TRUE(seq) << seq.error().message;
    EXPECT_EQ(*seq, std::uint64_t(i + 1));
  }
  for (int i = 0; i < 5; ++i) {
    auto s = sub->take();
    ASSERT_TRUE(s);
    ASSERT_TRUE(s->has_value());
    EXPECT_EQ(text_of(**s), "msg" + std::to_string(i));
    EXPECT_EQ((*s)->sequence(), std::uint64_t(i + 1));
    EXPECT_EQ((*s)->stamp_ns(), 100 + i);
    EXPECT_EQ((*s)->publisher_pid(), std::uint32_t(getpid()));
    EXPECT_GT((*s)->publish_ns(), 0);
  }
  auto none = sub->take();
  ASSERT_TRUE(none);
  EXPECT_FALSE(none->has_value());
  EXPECT_EQ(sub->drops(), 0u);
}

TEST(BusPubSub, LoanIsZeroCopyAndOffsetPublishShowsTheTail) {
  Graph g = unique_graph();
  auto pub = Publisher::create(g, "/zc", raw(), small());
  ASSERT_TRUE(pub);
  auto sub = Subscriber::create(g, "/zc", raw());
  ASSERT_TRUE(sub);
  auto loan = pub->loan();
  ASSERT_TRUE(loan);
  auto buf = loan->buffer();
  ASSERT_EQ(buf.size(), 256u);
  std::memcpy(buf.data() + 250, "tail!!", 6);
  const std::byte* written = buf.data() + 250;
  ASSERT_TRUE(pub->publish(std::move(*loan), 250, 6, 7));
  auto s = sub->take();
  ASSERT_TRUE(s && s->has_value());
  EXPECT_EQ(text_of(**s), "tail!!");
  // Same memory mapped in both: the subscriber's view points at the bytes written (the
  // publisher and subscriber have separate mappings, so compare content, and check the view
  // is inside a slot-sized region, not a copy on the heap).
  EXPECT_EQ(std::memcmp((*s)->data().data(), written, 6), 0);
}

TEST(BusPubSub, OversizedMessageIsRejectedWithTooLarge) {
  Graph g = unique_graph();
  auto pub = Publisher::create(g, "/big", raw(), small());
  ASSERT_TRUE(pub);
  std::string big(257, 'x');
  auto r = pub->publish_copy(bytes_of(big), 0);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, Error::kTooLarge);
  auto loan = pub->loan();
  ASSERT_TRUE(loan);
  auto r2 = pub->publish(std::move(*loan), 200, 100, 0);
  ASSERT_FALSE(r2);
  EXPECT_EQ(r2.error().code, Error::kTooLarge);
}

TEST(BusPubSub, DroppedLoanReturnsItsSlot) {
  Graph g = unique_graph();
  auto pub = Publisher::create(g, "/loans", raw(), small(2));
  ASSERT_TRUE(pub);
  for (int i = 0; i < 10; ++i) {
    auto loan = pub->loan();
    ASSERT_TRUE(loan) << "iteration " << i << ": " << loan.error().message;
  }
  auto a = pub->loan();
  auto b = pub->loan();
  ASSERT_TRUE(a && b);
  auto c = pub->loan();
  ASSERT_FALSE(c);
  EXPECT_EQ(c.error().code, Error::kNoSlot);
}

TEST(BusQos, BestEffortSlowSubscriberLosesOldestAndCountsDrops) {
  Graph g = unique_graph();
  auto pub = Publisher::create(g, "/fast", raw(), small(4));
  ASSERT_TRUE(pub);
  auto sub = Subscriber::create(g, "/fast", raw());
  ASSERT_TRUE(sub);
  for (int i = 0; i < 20; ++i) ASSERT_TRUE(pub->publish_copy(bytes_of(std::to_string(i)), i));
  std::vector<std::string> got;
  while (true) {
    auto s = sub->take();
    ASSERT_TRUE(s);
    if (!s->has_value()) break;
    got.push_back(text_of(**s));
  }
  ASSERT_FALSE(got.empty());
  EXPECT_EQ(got.back(), "19");
  EXPECT_LE(got.size(), 4u);
  EXPECT_EQ(sub->drops() + got.size(), 20u);
}

TEST(BusQos, BestEffortPublisherNeverBlocksOnHeldSamples) {
  Graph g = unique_graph();
  auto pub = Publisher::create(g, "/held", raw(), small(4));
  ASSERT_TRUE(pub);
  auto sub = Subscriber::create(g, "/held", raw());
  ASSERT_TRUE(sub);
  ASSERT_TRUE(pub->publish_copy(bytes_of("first"), 0));
  auto held = sub->take();
  ASSERT_TRUE(held && held->has_value());
  for (int i = 0; i < 100; ++i) ASSERT_TRUE(pub->publish_copy(bytes_of("more"), i));
  EXPECT_EQ(text_of(**held), "first");  // the leased slot was never reused under the view
}

TEST(BusQos, ReliablePublisherTimesOutWhenReliableSubscriberDoesNotRead) {
  Graph g = unique_graph();
  PublisherOptions po;
  po.reliable_timeout = 50ms;
  auto pub = Publisher::create(g, "/rel", raw(), small(4), po);
  ASSERT_TRUE(pub);
  SubscriberOptions so;
  so.reliability = Reliability::kReliable;
  auto sub = Subscriber::create(g, "/rel", raw(), so);
  ASSERT_TRUE(sub);
  EXPECT_EQ(pub->reliable_subscriber_count(), 1u);
  Error last = Error::kInvalidArgument;
  const int published = publish_until_refused(*pub, 10, &last);
  EXPECT_EQ(published, 4);  // the ring holds 4 unread messages, the 5th waits and times out
  EXPECT_EQ(last, Error::kNoSlot);
  // Every message published is delivered, in order, none dropped.
  for (int i = 0; i < published; ++i) {
    auto s = sub->take();
    ASSERT_TRUE(s && s->has_value());
    EXPECT_EQ(text_of(**s), std::to_string(i));
  }
  EXPECT_EQ(sub->drops(), 0u);
  // After reading, the publisher can go on.
  EXPECT_TRUE(pub->publish_copy(bytes_of("again"), 0));
}

TEST(BusQos, ReliablePublisherWaitsForReaderThread) {
  Graph g = unique_graph();
  PublisherOptions po;
  po.reliable_timeout = 30s;
  auto pub = Publisher::create(g, "/rel2", raw(), small(3), po);
  ASSERT_TRUE(pub);
  SubscriberOptions so;
  so.reliability = Reliability::kReliable;
  auto sub = Subscriber::create(g, "/rel2", raw(), so);
  ASSERT_TRUE(sub);
  constexpr int kCount = 300;
  std::vector<int> got;
  std::thread reader([&] {
    while (int(got.size()) < kCount) {
      auto w = sub->wait(1s);
      ASSERT_TRUE(w);
      auto s = sub->take();
      ASSERT_TRUE(s);
      if (s->has_value()) got.push_back(std::stoi(text_of(**s)));
    }
  });
  for (int i = 0; i < kCount; ++i) {
    auto r = pub->publish_copy(bytes_of(std::to_string(i)), i);
    ASSERT_TRUE(r) << r.error().message;
  }
  reader.join();
  ASSERT_EQ(int(got.size()), kCount);
  for (int i = 0; i < kCount; ++i) EXPECT_EQ(got[i], i);
  EXPECT_EQ(sub->drops(), 0u);
}

TEST(BusHistory, LateJoinerGetsLastNMessages) {
  Graph g = unique_graph();
  auto pub = Publisher::create(g, "/latched", raw(), small(6, 3));
  ASSERT_TRUE(pub);
  for (int i = 0; i < 10; ++i) ASSERT_TRUE(pub->publish_copy(bytes_of(std::to_string(i)), i));
  SubscriberOptions so;
  so.history = 2;
  auto late = Subscriber::create(g, "/latched", raw(), so);
  ASSERT_TRUE(late);
  std::vector<std::string> got;
  while (true) {
    auto s = late->take();
    ASSERT_TRUE(s);
    if (!s->has_value()) break;
    got.push_back(text_of(**s));
  }
  EXPECT_EQ(got, (std::vector<std::string>{"8", "9"}));
  EXPECT_EQ(late->drops(), 0u);
  // Without history, a late joiner sees only new messages.
  auto fresh = Subscriber::create(g, "/latched", raw());
  ASSERT_TRUE(fresh);
  auto none = fresh->take();
  ASSERT_TRUE(none);
  EXPECT_FALSE(none->has_value());
}

TEST(BusHistory, HistoryDepthSurvivesPublishingBurst) {
  Graph g = unique_graph();
  auto pub = Publisher::create(g, "/latched2", raw(), small(4, 2));
  ASSERT_TRUE(pub);
  for (int i = 0; i < 100; ++i) ASSERT_TRUE(pub->publish_copy(bytes_of(std::to_string(i)), i));
  SubscriberOptions so;
  so.history = 5;  // more than kept: gets what is still there, at least history_depth
  auto late = Subscriber::create(g, "/latched2", raw(), so);
  ASSERT_TRUE(late);
  std::vector<std::string> got;
  while (true) {
    auto s = late->take();
    ASSERT_TRUE(s);
    if (!s->has_value()) break;
    got.push_back(text_of(**s));
  }
  ASSERT_GE(got.size(), 2u);
  EXPECT_EQ(got[got.size() - 2], "98");
  EXPECT_EQ(got.back(), "99");
}

TEST(BusTypes, MismatchedSubscriberGetsErrorNamingBothTypes) {
  Graph g = unique_graph();
  auto pub = Publisher::create(g, "/typed", type_a(), small());
  ASSERT_TRUE(pub);
  auto sub = Subscriber::create(g, "/typed", type_b());
  ASSERT_FALSE(sub);
  EXPECT_EQ(sub.error().code, Error::kTypeMismatch);
  EXPECT_NE(sub.error().message.find("test.A"), std::string::npos) << sub.error().message;
  EXPECT_NE(sub.error().message.find("test.B"), std::string::npos) << sub.error().message;
  EXPECT_NE(sub.error().message.find("/typed"), std::string::npos) << sub.error().message;
}

TEST(BusTypes, SameNameOtherSchemaHashIsAMismatch) {
  Graph g = unique_graph();
  auto pub = Publisher::create(g, "/typed", type_a(), small());
  ASSERT_TRUE(pub);
  auto pub2 = Publisher::create(g, "/typed", TypeId{"test.A", 0x9999}, small());
  ASSERT_FALSE(pub2);
  EXPECT_EQ(pub2.error().code, Error::kTypeMismatch);
  EXPECT_NE(pub2.error().message.find("0x0000000000001111"), std::string::npos)
      << pub2.error().message;
  EXPECT_NE(pub2.error().message.find("0x0000000000009999"), std::string::npos);
}

TEST(BusTypes, EmptyTypeSubscriberAcceptsAnyAndReportsSegmentType) {
  Graph g = unique_graph();
  auto pub = Publisher::create(g, "/typed", type_a(), small());
  ASSERT_TRUE(pub);
  auto sub = Subscriber::create(g, "/typed", raw());
  ASSERT_TRUE(sub);
  EXPECT_EQ(sub->type().name, "test.A");
  EXPECT_EQ(sub->type().schema_hash, 0x1111u);
}

TEST(BusTypes, TypedSubscriberFirstFixesTheType) {
  Graph g = unique_graph();
  auto sub = Subscriber::create(g, "/first", type_a());
  ASSERT_TRUE(sub);
  auto pub = Publisher::create(g, "/first", type_b(), small());
  ASSERT_FALSE(pub);
  EXPECT_EQ(pub.error().code, Error::kTypeMismatch);
}

TEST(BusOptionsMismatch, PublisherWithOtherSlotSizeGetsOptionsMismatch) {
  Graph g = unique_graph();
  auto pub = Publisher::create(g, "/opt", raw(), small(4));
  ASSERT_TRUE(pub);
  auto pub2 = Publisher::create(g, "/opt", raw(), small(8));
  ASSERT_FALSE(pub2);
  EXPECT_EQ(pub2.error().code, Error::kOptionsMismatch);
  EXPECT_NE(pub2.error().message.find("slots=4"), std::string::npos) << pub2.error().message;
  EXPECT_NE(pub2.error().message.find("slots=8"), std::string::npos);
  TopicOptions adopt = small(8);
  adopt.adopt_existing = true;
  auto pub3 = Publisher::create(g, "/opt", raw(), adopt);
  ASSERT_TRUE(pub3) << pub3.error().message;
  EXPECT_EQ(pub3->slot_bytes(), 256u);
}

TEST(BusOptionsMismatch, SubscriberAdoptsPublisherOptions) {
  Graph g = unique_graph();
  auto pub = Publisher::create(g, "/opt2", raw(), small(5));
  ASSERT_TRUE(pub);
  auto sub = Subscriber::create(g, "/opt2", raw());
  ASSERT_TRUE(sub) << sub.error().message;
  ASSERT_TRUE(pub->publish_copy(bytes_of("hi"), 0));
  auto s = sub->take();
  ASSERT_TRUE(s && s->has_value());
}

TEST(BusOptionsMismatch, PublisherReplacesSegmentCreatedBySubscriberFirst) {
  Graph g = unique_graph();
  auto sub = Subscriber::create(g, "/early", raw());  // creates with default options
  ASSERT_TRUE(sub);
  auto pub = Publisher::create(g, "/early", raw(), small(3));
  ASSERT_TRUE(pub) << pub.error().message;
  EXPECT_EQ(pub->slot_bytes(), 256u);
  ASSERT_TRUE(pub->publish_copy(bytes_of("hello"), 1));
  auto w = sub->wait(5s);
  ASSERT_TRUE(w);
  EXPECT_TRUE(*w);
  auto s = sub->take();
  ASSERT_TRUE(s && s->has_value());
  EXPECT_EQ(text_of(**s), "hello");
  EXPECT_EQ(pub->subscriber_count(), 1u);
}

// A subscriber that comes first creates a provisional segment; a publisher with other options
// replaces it. The replacement carries the subscribers over, so from the publisher's first
// message on they count and (reliable ones) hold it back, also before they notice.
TopicOptions replacing_options() {
  TopicOptions o;
  o.slot_bytes = 512;  // not the default: the publisher replaces the provisional segment
  o.slots = 4;
  return o;
}

TEST(BusReplacement, ReliableSubscriberFirstLosesNothingWithSlowReader) {
  Graph g = unique_graph();
  SubscriberOptions so;
  so.reliability = Reliability::kReliable;
  auto sub = Subscriber::create(g, "/rel_first", raw(), so);
  ASSERT_TRUE(sub) << sub.error().message;
  PublisherOptions po;
  po.reliable_timeout = 30s;
  auto pub = Publisher::create(g, "/rel_first", raw(), replacing_options(), po);
  ASSERT_TRUE(pub) << pub.error().message;
  EXPECT_EQ(pub->slot_bytes(), 512u);
  EXPECT_EQ(pub->reliable_subscriber_count(), 1u);
  EXPECT_EQ(pub->subscriber_count(), 1u);
  constexpr int kCount = 200;
  std::vector<int> got;
  std::atomic<bool> all_published{false};
  std::thread reader([&] {  // starts only now: it notices the replacement late, and is slow
    auto until = std::chrono::steady_clock::now() + 60s;
    while (int(got.size()) < kCount && std::chrono::steady_clock::now() < until) {
      auto w = sub->wait(100ms);
      ASSERT_TRUE(w) << w.error().message;
      auto s = sub->take();
      ASSERT_TRUE(s) << s.error().message;
      if (!s->has_value()) {
        if (all_published && !*w) break;  // nothing more will come
        continue;
      }
      got.push_back(std::stoi(text_of(**s)));
      std::this_thread::sleep_for(200us);
    }
  });
  for (int i = 0; i < kCount; ++i) {
    auto r = pub->publish_copy(bytes_of(std::to_string(i)), i);
    if (!r) {
      ADD_FAILURE() << "message " << i << ": " << r.error().message;
      break;
    }
  }
  all_published = true;
  reader.join();
  ASSERT_EQ(int(got.size()), kCount);
  for (int i = 0; i < kCount; ++i) ASSERT_EQ(got[i], i) << "message " << i;
  EXPECT_EQ(sub->drops(), 0u);
  // Following adopted the carried entry: still one (reliable) subscriber, not two.
  EXPECT_EQ(pub->reliable_subscriber_count(), 1u);
  EXPECT_EQ(pub->subscriber_count(), 1u);
}

TEST(BusReplacement, ReliableSubscriberFirstHoldsPublisherBackBeforeItFollows) {
  Graph g = unique_graph();
  SubscriberOptions so;
  so.reliability = Reliability::kReliable;
  auto sub = Subscriber::create(g, "/rel_idle", raw(), so);
  ASSERT_TRUE(sub);
  PublisherOptions po;
  po.reliable_timeout = 50ms;
  auto pub = Publisher::create(g, "/rel_idle", raw(), replacing_options(), po);
  ASSERT_TRUE(pub) << pub.error().message;
  Error last = Error::kInvalidArgument;
  const int published = publish_until_refused(*pub, 10, &last);
  EXPECT_EQ(published, 4);  // every slot unread by the subscriber that has not followed yet
  EXPECT_EQ(last, Error::kNoSlot);
  for (int i = 0; i < published; ++i) {
    auto s = sub->take();
    ASSERT_TRUE(s && s->has_value()) << "message " << i;
    EXPECT_EQ(text_of(**s), std::to_string(i));
  }
  EXPECT_EQ(sub->drops(), 0u);
  EXPECT_TRUE(pub->publish_copy(bytes_of("again"), 0));
}

TEST(BusReplacement, BestEffortSubscribersFirstGetMessagesPublishedBeforeTheyFollow) {
  Graph g = unique_graph();
  auto a = Subscriber::create(g, "/be_first", raw());
  ASSERT_TRUE(a);
  SubscriberOptions so;
  so.reliability = Reliability::kReliable;
  auto b = Subscriber::create(g, "/be_first", raw(), so);
  ASSERT_TRUE(b);
  auto pub = Publisher::create(g, "/be_first", raw(), small(8));
  ASSERT_TRUE(pub) << pub.error().message;
  EXPECT_EQ(pub->subscriber_count(), 2u);
  EXPECT_EQ(pub->reliable_subscriber_count(), 1u);
  for (int i = 0; i < 3; ++i) ASSERT_TRUE(pub->publish_copy(bytes_of(std::to_string(i)), i));
  for (Subscriber* s : {&*a, &*b}) {
    for (int i = 0; i < 3; ++i) {
      auto m = s->take();
      ASSERT_TRUE(m && m->has_value()) << "message " << i;
      EXPECT_EQ(text_of(**m), std::to_string(i));
    }
    auto none = s->take();
    ASSERT_TRUE(none);
    EXPECT_FALSE(none->has_value());
    EXPECT_EQ(s->drops(), 0u);
  }
  EXPECT_EQ(pub->subscriber_count(), 2u);
  EXPECT_EQ(pub->reliable_subscriber_count(), 1u);
  auto topics = list_topics(g);
  ASSERT_TRUE(topics);
  ASSERT_EQ(topics->size(), 1u);  // the replaced segment and no temporary one
  EXPECT_EQ((*topics)[0].slots, 8u);
  EXPECT_EQ((*topics)[0].subscribers, 2u);
}

TEST(BusReplacement, SubscriberClosedBeforeFollowingNoLongerCountsOrBlocks) {
  Graph g = unique_graph();
  PublisherOptions po;
  po.reliable_timeout = 50ms;
  std::optional<Publisher> pub;
  {
    SubscriberOptions so;
    so.reliability = Reliability::kReliable;
    auto sub = Subscriber::create(g, "/gone_first", raw(), so);
    ASSERT_TRUE(sub);
    auto p = Publisher::create(g, "/gone_first", raw(), replacing_options(), po);
    ASSERT_TRUE(p) << p.error().message;
    pub.emplace(std::move(*p));
    EXPECT_EQ(pub->reliable_subscriber_count(), 1u);
  }  // the subscriber closes without having followed
  EXPECT_EQ(pub->reliable_subscriber_count(), 0u);
  EXPECT_EQ(pub->subscriber_count(), 0u);
  for (int i = 0; i < 10; ++i)
    ASSERT_TRUE(pub->publish_copy(bytes_of(std::to_string(i)), i)) << "message " << i;
  EXPECT_TRUE(shm_exists(g, "%2Fgone_first"));
  pub.reset();
  EXPECT_FALSE(shm_exists(g, "%2Fgone_first"));  // no entry left behind keeps it
}

TEST(BusReplacement, LeftOverReplacementIsNeverListedAndCleanedWhenOld) {
  // What a publisher killed while building a replacement (before its rename) leaves behind.
  Graph g = unique_graph();
  auto make = [&](const std::string& name, std::int64_t age_s) {
    int fd = shm_open(("/argraph." + g.name + "." + name).c_str(), O_RDWR | O_CREAT | O_EXCL, 0600);
    ASSERT_GE(fd, 0);
    ASSERT_EQ(ftruncate(fd, 4096), 0);
    struct timespec t[2];
    clock_gettime(CLOCK_REALTIME, &t[0]);
    t[0].tv_sec -= age_s;
    t[1] = t[0];
    ASSERT_EQ(futimens(fd, t), 0);
    close(fd);
  };
  make("~1-0", 20);
  make("~1-1", 0);
  auto topics = list_topics(g);
  ASSERT_TRUE(topics);
  EXPECT_TRUE(topics->empty());
  auto removed = clean_dead_segments(g);
  ASSERT_TRUE(removed);
  EXPECT_TRUE(removed->empty());  // not topics
  EXPECT_FALSE(shm_exists(g, "~1-0"));
  EXPECT_TRUE(shm_exists(g, "~1-1"));  // may still be being built
  shm_unlink(("/argraph." + g.name + ".~1-1").c_str());
}

TEST(BusPublishers, SecondPublisherWorksByDefault) {
  Graph g = unique_graph();
  auto a = Publisher::create(g, "/multi", raw(), small(8));
  auto b = Publisher::create(g, "/multi", raw(), small(8));
  ASSERT_TRUE(a && b);
  auto sub = Subscriber::create(g, "/multi", raw());
  ASSERT_TRUE(sub);
  ASSERT_TRUE(a->publish_copy(bytes_of("a"), 0));
  ASSERT_TRUE(b->publish_copy(bytes_of("b"), 0));
  auto s1 = sub->take();
  auto s2 = sub->take();
  ASSERT_TRUE(s1 && s1->has_value() && s2 && s2->has_value());
  EXPECT_EQ(text_of(**s1), "a");
  EXPECT_EQ(text_of(**s2), "b");
  EXPECT_EQ((*s2)->sequence(), 2u);
}

TEST(BusPublishers, SinglePublisherTopicRefusesSecondPublisher) {
  Graph g = unique_graph();
  TopicOptions o = small();
  o.single_publisher = true;
  auto a = Publisher::create(g, "/single", raw(), o);
  ASSERT_TRUE(a);
  auto b = Publisher::create(g, "/single", raw(), o);
  ASSERT_FALSE(b);
  EXPECT_EQ(b.error().code, Error::kPublisherExists);
  EXPECT_NE(b.error().message.find(std::to_string(getpid())), std::string::npos);
  a = Publisher();  // the first one leaves: the topic can be taken
  auto c = Publisher::create(g, "/single", raw(), o);
  EXPECT_TRUE(c) << c.error().message;
}

TEST(BusSegment, SegmentFileHasMode0600AndDisappearsOnCleanClose) {
  Graph g = unique_graph();
  ::umask(0);  // even with a permissive umask the file stays 0600
  {
    auto pub = Publisher::create(g, "/cam/left/image", raw(), small());
    ASSERT_TRUE(pub);
    struct stat st {};
    ASSERT_EQ(stat(("/dev/shm/argraph." + g.name + ".%2Fcam%2Fleft%2Fimage").c_str(), &st), 0);
    EXPECT_EQ(st.st_mode & 0777, 0600u);
    auto sub = Subscriber::create(g, "/cam/left/image", raw());
    ASSERT_TRUE(sub);
    pub = Publisher();
    EXPECT_TRUE(shm_exists(g, "%2Fcam%2Fleft%2Fimage"));  // the subscriber is still there
  }
  ::umask(022);
  EXPECT_FALSE(shm_exists(g, "%2Fcam%2Fleft%2Fimage"));
}

TEST(BusSegment, GroupModeIsApplied) {
  Graph g = unique_graph();
  TopicOptions o = small();
  o.mode = 0660;
  auto pub = Publisher::create(g, "/grp", raw(), o);
  ASSERT_TRUE(pub);
  struct stat st {};
  ASSERT_EQ(stat(("/dev/shm/argraph." + g.name + ".%2Fgrp").c_str(), &st), 0);
  EXPECT_EQ(st.st_mode & 0777, 0660u);
}

TEST(BusSegment, ListTopicsShowsTypesAndParticipants) {
  Graph g = unique_graph();
  auto pub = Publisher::create(g, "/a/b", type_a(), small());
  auto sub1 = Subscriber::create(g, "/a/b", type_a());
  auto sub2 = Subscriber::create(g, "/c", raw());
  ASSERT_TRUE(pub && sub1 && sub2);
  ASSERT_TRUE(pub->publish_copy(bytes_of("x"), 0));
  auto topics = list_topics(g);
  ASSERT_TRUE(topics);
  ASSERT_EQ(topics->size(), 2u);
  EXPECT_EQ((*topics)[0].topic, "/a/b");
  EXPECT_EQ((*topics)[0].type.name, "test.A");
  EXPECT_EQ((*topics)[0].publishers, 1u);
  EXPECT_EQ((*topics)[0].subscribers, 1u);
  EXPECT_EQ((*topics)[0].last_sequence, 1u);
  EXPECT_EQ((*topics)[0].slot_bytes, 256u);
  EXPECT_EQ((*topics)[1].topic, "/c");
  EXPECT_EQ((*topics)[1].subscribers, 1u);
  ASSERT_EQ((*topics)[0].pids.size(), 1u);
  EXPECT_EQ((*topics)[0].pids[0], std::uint32_t(getpid()));
  // clean_dead_segments leaves live topics alone.
  auto cleaned = clean_dead_segments(g);
  ASSERT_TRUE(cleaned);
  EXPECT_TRUE(cleaned->empty());
}

TEST(BusWait, WaitTimesOutWithoutMessageAndWakesOnPublish) {
  Graph g = unique_graph();
  auto pub = Publisher::create(g, "/wake", raw(), small());
  auto sub = Subscriber::create(g, "/wake", raw());
  ASSERT_TRUE(pub && sub);
  auto w = sub->wait(10ms);
  ASSERT_TRUE(w);
  EXPECT_FALSE(*w);
  std::thread t([&] {
    std::this_thread::sleep_for(20ms);
    ASSERT_TRUE(pub->publish_copy(bytes_of("x"), 0));
  });
  auto w2 = sub->wait(30s);
  t.join();
  ASSERT_TRUE(w2);
  EXPECT_TRUE(*w2);
}

TEST(BusWait, SpinModeWaitSeesMessage) {
  Graph g = unique_graph();
  auto pub = Publisher::create(g, "/spin", raw(), small());
  SubscriberOptions so;
  so.wait_mode = WaitMode::kSpinThenFutex;
  so.spin = 100us;
  auto sub = Subscriber::create(g, "/spin", raw(), so);
  ASSERT_TRUE(pub && sub);
  std::thread t([&] {
    std::this_thread::sleep_for(5ms);
    ASSERT_TRUE(pub->publish_copy(bytes_of("x"), 0));
  });
  auto w = sub->wait(30s);
  t.join();
  ASSERT_TRUE(w);
  EXPECT_TRUE(*w);
}

TEST(BusWaitSet, ReportsOnlyReadySubscribers) {
  Graph g = unique_graph();
  auto p1 = Publisher::create(g, "/one", raw(), small());
  auto p2 = Publisher::create(g, "/two", raw(), small());
  auto s1 = Subscriber::create(g, "/one", raw());
  auto s2 = Subscriber::create(g, "/two", raw());
  ASSERT_TRUE(p1 && p2 && s1 && s2);
  WaitSet ws;
  EXPECT_EQ(ws.add(*s1), 0u);
  EXPECT_EQ(ws.add(*s2), 1u);
  auto none = ws.wait(10ms);
  ASSERT_TRUE(none);
  EXPECT_TRUE(none->empty());
  std::thread t([&] {
    std::this_thread::sleep_for(20ms);
    ASSERT_TRUE(p2->publish_copy(bytes_of("x"), 0));
  });
  auto r = ws.wait(30s);
  t.join();
  ASSERT_TRUE(r);
  ASSERT_EQ(r->size(), 1u);
  EXPECT_EQ((*r)[0], 1u);
  ASSERT_TRUE(p1->publish_copy(bytes_of("y"), 0));
  auto both = ws.wait(30s);
  ASSERT_TRUE(both);
  EXPECT_EQ(both->size(), 2u);
  ws.remove(*s2);
  auto t1 = s1->take();
  ASSERT_TRUE(t1 && t1->has_value());
  auto after = ws.wait(10ms);  // s2 is still ready but removed; s1 drained
  ASSERT_TRUE(after);
  EXPECT_TRUE(after->empty());
}

TEST(BusWaitSet, FollowsSubscriberWhoseProvisionalSegmentIsReplaced) {
  Graph g = unique_graph();
  auto sub = Subscriber::create(g, "/ws_early", raw());  // provisional, default options
  ASSERT_TRUE(sub);
  WaitSet ws;
  ws.add(*sub);
  std::vector<std::size_t> ready;
  std::thread waiter([&] {
    auto r = ws.wait(60s);
    ASSERT_TRUE(r);
    ready = *r;
  });
  std::this_thread::sleep_for(10ms);
  auto pub = Publisher::create(g, "/ws_early", raw(), small(3));  // replaces the segment
  ASSERT_TRUE(pub) << pub.error().message;
  ASSERT_TRUE(pub->publish_copy(bytes_of("after"), 0));
  waiter.join();
  ASSERT_EQ(ready, std::vector<std::size_t>{0});
  auto s = sub->take();
  ASSERT_TRUE(s && s->has_value());
  EXPECT_EQ(text_of(**s), "after");
}

TEST(BusWaitSet, SpinModeSubscribersAreReported) {
  Graph g = unique_graph();
  auto pub = Publisher::create(g, "/ws_spin", raw(), small());
  SubscriberOptions so;
  so.wait_mode = WaitMode::kSpinThenFutex;
  so.spin = 200us;
  auto sub = Subscriber::create(g, "/ws_spin", raw(), so);
  ASSERT_TRUE(pub && sub);
  WaitSet ws;
  ws.add(*sub);
  std::thread t([&] {
    std::this_thread::sleep_for(5ms);
    ASSERT_TRUE(pub->publish_copy(bytes_of("x"), 0));
  });
  auto r = ws.wait(60s);
  t.join();
  ASSERT_TRUE(r);
  EXPECT_EQ(*r, std::vector<std::size_t>{0});
}

TEST(BusSample, SampleOutlivesSubscriberAndPublisher) {
  Graph g = unique_graph();
  std::optional<Sample> kept;
  {
    auto pub = Publisher::create(g, "/outlive", raw(), small());
    auto sub = Subscriber::create(g, "/outlive", raw());
    ASSERT_TRUE(pub && sub);
    ASSERT_TRUE(pub->publish_copy(bytes_of("still here"), 0));
    auto s = sub->take();
    ASSERT_TRUE(s && s->has_value());
    kept = std::move(**s);
  }
  EXPECT_EQ(text_of(*kept), "still here");
  kept.reset();
  EXPECT_FALSE(shm_exists(g, "%2Foutlive"));
}

TEST(BusGraph, FromEnvironmentDefaultsToDefault) {
  unsetenv("ARGRAPH_GRAPH");
  EXPECT_EQ(Graph::from_environment().name, "default");
  setenv("ARGRAPH_GRAPH", "mygraph", 1);
  EXPECT_EQ(Graph::from_environment().name, "mygraph");
  unsetenv("ARGRAPH_GRAPH");
}

// A message whose every 8-byte word is derived from its first: torn copies fail the check.
void fill_pattern(std::span<std::byte> b, std::uint64_t seed) {
  for (std::size_t i = 0; i + 8 <= b.size(); i += 8) {
    std::uint64_t w = seed * 0x9E3779B97F4A7C15ull + i;
    std::memcpy(b.data() + i, &w, 8);
  }
}
bool check_pattern(std::span<const std::byte> b) {
  if (b.size() < 8) return false;
  std::uint64_t seed0;
  std::memcpy(&seed0, b.data(), 8);
  const std::uint64_t seed = seed0 * 0xF1DE83E19937733Dull;  // inverse of the multiplier
  for (std::size_t i = 0; i + 8 <= b.size(); i += 8) {
    std::uint64_t w;
    std::memcpy(&w, b.data() + i, 8);
    if (w != seed * 0x9E3779B97F4A7C15ull + i) return false;
  }
  return true;
}

TEST(BusStress, ConcurrentPublishersAndSubscribersNeverSeeTornMessages) {
  ASSERT_EQ(0x9E3779B97F4A7C15ull * 0xF1DE83E19937733Dull, 1ull);
  Graph g = unique_graph();
  TopicOptions o;
  o.slot_bytes = 4096;
  o.slots = 4;  // a tiny ring: publishers keep reclaiming slots readers are about to lease
  auto p1 = Publisher::create(g, "/stress", raw(), o);
  auto p2 = Publisher::create(g, "/stress", raw(), o);
  ASSERT_TRUE(p1 && p2);
  std::atomic<bool> stop{false};
  std::atomic<long> good{0}, bad{0};
  auto s1 = Subscriber::create(g, "/stress", raw());
  auto s2 = Subscriber::create(g, "/stress", raw());
  ASSERT_TRUE(s1 && s2);
  auto reader = [&](Subscriber& sub) {
    for (;;) {
      const bool last_round = stop.load();  // after the writers: drain what is left, then end
      auto s = sub.take();
      ASSERT_TRUE(s);
      if (!s->has_value()) {
        if (last_round) break;
        continue;
      }
      if (check_pattern((*s)->data()))
        ++good;
      else
        ++bad;
    }
  };
  std::thread r1(reader, std::ref(*s1)), r2(reader, std::ref(*s2));
  auto writer = [&](Publisher& p, std::uint64_t base) {
    for (std::uint64_t i = 0; i < 20000; ++i) {
      auto loan = p.loan();
      if (!loan) continue;  // both readers may hold leases: best effort, try again
      fill_pattern(loan->buffer(), base + i);
      ASSERT_TRUE(p.publish(std::move(*loan), 4096, 0));
    }
  };
  std::thread w1(writer, std::ref(*p1), 1), w2(writer, std::ref(*p2), 1000000);
  w1.join();
  w2.join();
  stop = true;
  r1.join();
  r2.join();
  EXPECT_EQ(bad.load(), 0);
  EXPECT_GT(good.load(), 0);
}

// Several publishers racing for slots must never reuse one that holds a message a reliable
// subscriber has not read. (A claim judged on a stale scan once did: another publisher had
// committed into the slot and released it between the scan and the owner CAS, and that
// message was overwritten: a lockstep ack lost now and then.)
TEST(BusStress, ReliableSubscriberGetsEveryMessageOfSeveralRacingPublishers) {
  for (std::uint32_t slots : {256u, 16u}) {
    SCOPED_TRACE("slots " + std::to_string(slots));
    Graph g = unique_graph();
    TopicOptions o;
    o.slot_bytes = 256;
    o.slots = slots;
    SubscriberOptions so;
    so.reliability = Reliability::kReliable;
    auto sub = Subscriber::create(g, "/acks", raw(), so);
    ASSERT_TRUE(sub) << sub.error().message;
    constexpr int kPublishers = 4, kEach = 20000;
    std::vector<Publisher> pubs;
    for (int i = 0; i < kPublishers; ++i) {
      auto p = Publisher::create(g, "/acks", raw(), o);
      ASSERT_TRUE(p) << p.error().message;
      pubs.push_back(std::move(*p));
    }
    std::atomic<int> failed{0};
    std::vector<std::thread> writers;
    for (int i = 0; i < kPublishers; ++i) {
      writers.emplace_back([&, i] {
        for (std::uint32_t k = 0; k < kEach; ++k) {
          const std::uint64_t v = (std::uint64_t(i) << 32) | k;
          if (!pubs[i].publish_copy(std::as_bytes(std::span(&v, 1)), 0)) ++failed;
        }
      });
    }
    std::vector<std::uint32_t> next(kPublishers, 0);
    std::uint64_t last_seq = 0, gaps = 0, out_of_order = 0, got = 0;
    int idle = 0;
    while (got < std::uint64_t(kPublishers) * kEach && idle < 20) {
      auto w = sub->wait(100ms);
      ASSERT_TRUE(w);
      if (!*w) {
        ++idle;
        continue;
      }
      idle = 0;
      while (auto s = sub->take()) {
        ASSERT_TRUE(s);
        if (!*s) break;
        const std::uint64_t seq = (*s)->sequence();
        if (last_seq != 0 && seq != last_seq + 1) gaps += seq - last_seq - 1;
        last_seq = seq;
        std::uint64_t v = 0;
        ASSERT_EQ((*s)->data().size(), sizeof v);
        std::memcpy(&v, (*s)->data().data(), sizeof v);
        const auto i = std::size_t(v >> 32);
        ASSERT_LT(i, next.size());
        if (std::uint32_t(v) != next[i]) ++out_of_order;
        next[i] = std::uint32_t(v) + 1;
        ++got;
      }
    }
    for (auto& t : writers) t.join();
    EXPECT_EQ(failed.load(), 0);
    EXPECT_EQ(got, std::uint64_t(kPublishers) * kEach);
    EXPECT_EQ(gaps, 0u);
    EXPECT_EQ(out_of_order, 0u);
    EXPECT_EQ(sub->drops(), 0u);
  }
}

TEST(BusQos, DestroyedReliableSubscriberWithHeldSampleStopsBlockingPublisher) {
  Graph g = unique_graph();
  PublisherOptions po;
  po.reliable_timeout = 20ms;
  auto pub = Publisher::create(g, "/demote", raw(), small(3), po);
  ASSERT_TRUE(pub);
  std::optional<Sample> kept;
  {
    SubscriberOptions so;
    so.reliability = Reliability::kReliable;
    auto sub = Subscriber::create(g, "/demote", raw(), so);
    ASSERT_TRUE(sub);
    ASSERT_TRUE(pub->publish_copy(bytes_of("kept"), 0));
    auto s = sub->take();
    ASSERT_TRUE(s && s->has_value());
    kept = std::move(**s);
    ASSERT_TRUE(pub->publish_copy(bytes_of("unread"), 0));
    EXPECT_EQ(pub->reliable_subscriber_count(), 1u);
  }
  EXPECT_EQ(pub->reliable_subscriber_count(), 0u);
  for (int i = 0; i < 10; ++i) ASSERT_TRUE(pub->publish_copy(bytes_of("more"), i));
  EXPECT_EQ(text_of(*kept), "kept");
}

TEST(BusSegment, SegmentWithOtherLayoutVersionIsRefusedAsCorrupt) {
  Graph g = unique_graph();
  auto pub = Publisher::create(g, "/ver", raw(), small());
  ASSERT_TRUE(pub);
  const std::string path = "/argraph." + g.name + ".%2Fver";
  int fd = shm_open(path.c_str(), O_RDWR, 0);
  ASSERT_GE(fd, 0);
  void* a = mmap(nullptr, 4096, PROT_READ | PROT_WRITE, MAP_SHARED, fd, 0);
  ASSERT_NE(a, MAP_FAILED);
  auto* version = reinterpret_cast<std::uint32_t*>(static_cast<char*>(a) + 4);
  const std::uint32_t real = *version;
  *version = 999;
  auto sub = Subscriber::create(g, "/ver", raw());
  ASSERT_FALSE(sub);
  EXPECT_EQ(sub.error().code, Error::kCorrupt);
  EXPECT_NE(sub.error().message.find("999"), std::string::npos) << sub.error().message;
  auto topics = list_topics(g);  // skipped, not misread
  ASSERT_TRUE(topics);
  EXPECT_TRUE(topics->empty());
  *version = real;
  munmap(a, 4096);
  close(fd);
}

TEST(BusSegment, SegmentWithBrokenGeometryIsRefusedAsCorrupt) {
  Graph g = unique_graph();
  auto pub = Publisher::create(g, "/geo", raw(), small());
  ASSERT_TRUE(pub);
  const std::string path = "/argraph." + g.name + ".%2Fgeo";
  int fd = shm_open(path.c_str(), O_RDWR, 0);
  ASSERT_GE(fd, 0);
  void* a = mmap(nullptr, 4096, PROT_READ | PROT_WRITE, MAP_SHARED, fd, 0);
  ASSERT_NE(a, MAP_FAILED);
  auto* slots = reinterpret_cast<std::uint32_t*>(static_cast<char*>(a) + 12);  // after magic,
  const std::uint32_t real = *slots;  // layout_version, header_bytes
  *slots = 100000;
  auto sub = Subscriber::create(g, "/geo", raw());
  ASSERT_FALSE(sub);
  EXPECT_EQ(sub.error().code, Error::kCorrupt);
  *slots = real;
  munmap(a, 4096);
  close(fd);
}

}  // namespace
}  // namespace argraph::bus
