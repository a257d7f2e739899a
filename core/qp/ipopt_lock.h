#pragma once
// The one lock of every Ipopt call in the process. Debian's Ipopt solves its linear systems with
// MUMPS, which is not thread-safe (shared Fortran module state; coin-or/Ipopt#733): IpoptQpSolver
// (core/qp/ipopt_qp_solver.h) and the baseline's DirectCollocation (core/baseline/collocation.h)
// hold it around every Ipopt application they create or run, so a baseline solve and an SCvx QP
// fallback on other threads never run MUMPS at once.

#include <mutex>
#include <string>

namespace insat {

/// The process-wide Ipopt lock.
std::mutex& IpoptLock();

/// An Ipopt::ApplicationReturnStatus in words ("solve succeeded", "restoration failed", …).
std::string IpoptStatusName(int status);

}  // namespace insat
