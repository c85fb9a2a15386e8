#include "capstack/kinematics/kinematics.hpp"

namespace capstack::kinematics {

using model::JointType;

KinematicsData::KinematicsData(const model::RobotModel& model)
    : q(Eigen::VectorXd::Zero(model.nq)),
      X_WL(model.links.size(), Eigen::Isometry3d::Identity()),
      axis_W(model.joints.size(), Eigen::Vector3d::UnitZ()),
      origin_W(model.joints.size(), Eigen::Vector3d::Zero()) {}

void forwardKinematics(const model::RobotModel& model, KinematicsData& data,
                       const Eigen::Ref<const Eigen::VectorXd>& q) {
  data.q = q;
  data.X_WL[0].setIdentity();
  for (std::size_t ji = 0; ji < model.joints.size(); ++ji) {
    const model::Joint& j = model.joints[ji];
    const Eigen::Isometry3d& X_WP = data.X_WL[static_cast<std::size_t>(j.parent_link)];
    Eigen::Isometry3d& X_WC = data.X_WL[static_cast<std::size_t>(j.child_link)];
    // X_WJ = X_WP * X_PJ, written out to avoid the full 4×4 product.
    const Eigen::Matrix3d R_WJ = X_WP.linear() * j.X_PJ.linear();
    const Eigen::Vector3d p_WJ = X_WP.linear() * j.X_PJ.translation() + X_WP.translation();
    data.origin_W[ji] = p_WJ;
    if (j.type == JointType::Fixed) {
      X_WC.linear() = R_WJ;
      X_WC.translation() = p_WJ;
      continue;
    }
    const double value = j.multiplier * q[j.q_index] + j.offset;
    const Eigen::Vector3d axis_W = R_WJ * j.axis;
    data.axis_W[ji] = axis_W;
    if (j.type == JointType::Prismatic) {
      X_WC.linear() = R_WJ;
      X_WC.translation() = p_WJ + value * axis_W;
    } else {
      X_WC.linear() = R_WJ * Eigen::AngleAxisd(value, j.axis).toRotationMatrix();
      X_WC.translation() = p_WJ;
    }
  }
}

void linkJacobian(const model::RobotModel& model, const KinematicsData& data, int link,
                  Eigen::Ref<Matrix6X> J) {
  J.setZero();
  const Eigen::Vector3d o = data.X_WL[static_cast<std::size_t>(link)].translation();
  for (const int ji : model.support[static_cast<std::size_t>(link)]) {
    const model::Joint& j = model.joints[static_cast<std::size_t>(ji)];
    const Eigen::Vector3d& z = data.axis_W[static_cast<std::size_t>(ji)];
    if (j.type == JointType::Prismatic) {
      J.col(j.q_index).head<3>() += j.multiplier * z;
    } else {
      J.col(j.q_index).head<3>() += j.multiplier * z.cross(o - data.origin_W[static_cast<std::size_t>(ji)]);
      J.col(j.q_index).tail<3>() += j.multiplier * z;
    }
  }
}

void shiftJacobian(const Eigen::Vector3d& r_W, Eigen::Ref<Matrix6X> J) {
  // v_p = v_o − S(r) ω = v_o + ω × r, column by column.
  for (Eigen::Index c = 0; c < J.cols(); ++c) {
    const Eigen::Vector3d w = J.col(c).tail<3>();
    J.col(c).head<3>() += w.cross(r_W);
  }
}

void pointJacobian(const model::RobotModel& model, const KinematicsData& data, int link,
                   const Eigen::Vector3d& p_W, Eigen::Ref<Matrix6X> J) {
  linkJacobian(model, data, link, J);
  shiftJacobian(p_W - data.X_WL[static_cast<std::size_t>(link)].translation(), J);
}

void pointJacobianLinear(const model::RobotModel& model, const KinematicsData& data, int link,
                         const Eigen::Vector3d& p_W, Eigen::Ref<Eigen::Matrix<double, 3, Eigen::Dynamic>> Jv) {
  Jv.setZero();
  for (const int ji : model.support[static_cast<std::size_t>(link)]) {
    const model::Joint& j = model.joints[static_cast<std::size_t>(ji)];
    const Eigen::Vector3d& z = data.axis_W[static_cast<std::size_t>(ji)];
    if (j.type == JointType::Prismatic)
      Jv.col(j.q_index) += j.multiplier * z;
    else
      Jv.col(j.q_index) += j.multiplier * z.cross(p_W - data.origin_W[static_cast<std::size_t>(ji)]);
  }
}

}  // namespace capstack::kinematics
