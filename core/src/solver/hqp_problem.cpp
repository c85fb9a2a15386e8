// The public problem containers (Level, HqpProblem) and toString(Status).
#include "capstack/solver/hqp.hpp"

namespace capstack::solver {

using Eigen::Index;
using Eigen::MatrixXd;
using Eigen::VectorXd;

const char* toString(Status s) noexcept {
  switch (s) {
    case Status::Solved: return "Solved";
    case Status::RowsRejected: return "RowsRejected";
    case Status::MaxIterations: return "MaxIterations";
    case Status::InvalidInput: return "InvalidInput";
    case Status::NumericalFailure: return "NumericalFailure";
  }
  return "?";
}

Level::Level(Index n_vars, Index capacity)
    : At_(MatrixXd::Zero(n_vars, capacity)),
      l_(VectorXd::Zero(capacity)),
      u_(VectorXd::Zero(capacity)),
      unit_(static_cast<std::size_t>(capacity), -1) {}

Index Level::addRow(const Eigen::Ref<const Eigen::RowVectorXd>& a, double lower, double upper) noexcept {
  if (rows_ >= capacity() || a.size() != numVars()) return -1;
  At_.col(rows_) = a.transpose();
  l_[rows_] = lower;
  u_[rows_] = upper;
  unit_[static_cast<std::size_t>(rows_)] = -1;
  return rows_++;
}

Index Level::addBound(Index var, double lower, double upper) noexcept {
  if (rows_ >= capacity() || var < 0 || var >= numVars()) return -1;
  At_.col(rows_).setZero();
  At_(var, rows_) = 1.0;
  l_[rows_] = lower;
  u_[rows_] = upper;
  unit_[static_cast<std::size_t>(rows_)] = var;
  return rows_++;
}

HqpProblem::HqpProblem(Index n, std::span<const Index> capacity_per_level) : n_vars(n) {
  levels.reserve(capacity_per_level.size());
  for (Index c : capacity_per_level) levels.emplace_back(n, c);
}

}  // namespace capstack::solver
