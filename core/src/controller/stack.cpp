#include "capstack/controller/stack.hpp"

#include <algorithm>
#include <stdexcept>

namespace capstack::controller {

void Stack::checkNew(const TaskPtr& task, const std::string& except) const {
  if (!task) throw std::invalid_argument("no task given");
  if (task->name().empty()) throw std::invalid_argument("a task needs a name");
  if (task->name() != except && find(task->name()) != nullptr)
    throw std::invalid_argument("a task named '" + task->name() + "' is already on the stack");
}

void Stack::dropEmptyLevels() {
  levels_.erase(std::remove_if(levels_.begin(), levels_.end(), [](const auto& l) { return l.empty(); }), levels_.end());
}

void Stack::push(TaskPtr task) {
  checkNew(task);
  levels_.push_back({std::move(task)});
  ++version_;
}

Stack::TaskPtr Stack::pop() {
  if (levels_.empty()) throw std::invalid_argument("the stack is empty");
  TaskPtr t = levels_.back().back();
  levels_.back().pop_back();
  dropEmptyLevels();
  ++version_;
  return t;
}

void Stack::insert(TaskPtr task, int level, bool share) {
  checkNew(task);
  const int n = levelCount();
  if (share) {
    if (level < 0 || level >= n)
      throw std::invalid_argument("task '" + task->name() + "': no level " + std::to_string(level) + " to share (levels 0.." + std::to_string(n - 1) + ")");
    levels_[static_cast<std::size_t>(level)].push_back(std::move(task));
  } else {
    if (level < 0 || level > n)
      throw std::invalid_argument("task '" + task->name() + "': priority " + std::to_string(level) + " out of range 0.." + std::to_string(n));
    levels_.insert(levels_.begin() + level, std::vector<TaskPtr>{std::move(task)});
  }
  ++version_;
}

Stack::TaskPtr Stack::remove(const std::string& name) {
  for (auto& l : levels_)
    for (auto it = l.begin(); it != l.end(); ++it)
      if ((*it)->name() == name) {
        TaskPtr t = *it;
        l.erase(it);
        dropEmptyLevels();
        ++version_;
        return t;
      }
  throw std::invalid_argument("no task named '" + name + "' on the stack");
}

void Stack::move(const std::string& name, int level, bool share) {
  const std::vector<std::vector<TaskPtr>> before = levels_;
  TaskPtr t = remove(name);
  try {
    insert(std::move(t), level, share);
  } catch (...) {
    levels_ = before;  // a failed move changes nothing
    throw;
  }
}

Stack::TaskPtr Stack::replace(const std::string& name, TaskPtr task) {
  checkNew(task, name);
  for (auto& l : levels_)
    for (auto& slot : l)
      if (slot->name() == name) {
        TaskPtr old = std::move(slot);
        slot = std::move(task);
        ++version_;
        return old;
      }
  throw std::invalid_argument("no task named '" + name + "' on the stack");
}

void Stack::clear() {
  levels_.clear();
  ++version_;
}

tasks::Task* Stack::find(const std::string& name) const {
  for (const auto& l : levels_)
    for (const auto& t : l)
      if (t->name() == name) return t.get();
  return nullptr;
}

int Stack::levelOf(const std::string& name) const {
  for (std::size_t i = 0; i < levels_.size(); ++i)
    for (const auto& t : levels_[i])
      if (t->name() == name) return static_cast<int>(i);
  return -1;
}

}  // namespace capstack::controller
