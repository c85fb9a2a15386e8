#pragma once
// The Stack of Tasks: named tasks on priority levels (0 = highest), edited at run time between
// ticks. Several tasks may share a level; a level left empty disappears. Edits throw
// std::invalid_argument with a message naming the task (they come from operators, not the loop).

#include "capstack/tasks/task.hpp"

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace capstack::controller {

class Stack {
 public:
  using TaskPtr = std::shared_ptr<tasks::Task>;

  int levelCount() const { return static_cast<int>(levels_.size()); }
  const std::vector<TaskPtr>& level(int i) const { return levels_[static_cast<std::size_t>(i)]; }
  const std::vector<std::vector<TaskPtr>>& levels() const { return levels_; }

  // SoT push: the task becomes a new lowest-priority level. Pop: remove the lowest level's last task.
  void push(TaskPtr task);
  TaskPtr pop();
  // Insert at priority `level`: as a new level before the current level `level` (level ==
  // levelCount() appends), or, with share = true, into the existing level `level`.
  void insert(TaskPtr task, int level, bool share = false);
  TaskPtr remove(const std::string& name);
  // Move a task to `level` (same meaning as insert, indices counted after taking it out).
  void move(const std::string& name, int level, bool share = false);
  // Replace a task in place (same level and position); the new task may have another name.
  TaskPtr replace(const std::string& name, TaskPtr task);
  void clear();

  tasks::Task* find(const std::string& name) const;
  int levelOf(const std::string& name) const;  // -1 when absent
  // Incremented by every edit, so the controller knows when to resize the solver.
  std::uint64_t version() const { return version_; }

 private:
  void checkNew(const TaskPtr& task, const std::string& except = "") const;
  void dropEmptyLevels();
  std::vector<std::vector<TaskPtr>> levels_;
  std::uint64_t version_ = 0;
};

}  // namespace capstack::controller
