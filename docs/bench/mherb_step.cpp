// The C++ peer of docs/performance.md: mherb/kalman's UnscentedKalmanFilter
// (Eigen 3.4) on the workload of ukf-core's step_loop example: n = 6, m = 3,
// the paper's slip model (`PaperSlip` in crates/ukf-core/tests/common/mod.rs:
// explicit Euler, wrapped heading), van der Merwe (1, 2, 0), P0, Q and R of
// that file, u = (16, 17), z = (0.02, 0.01, 0.8), dt = 0.02. The peer reuses
// the propagated sigma points in its update and has no angle hooks (plain
// means). Built and run by docs/bench/mherb.sh; prints the time per
// predict+update and a checksum.
//
// Usage: mherb_step <steps>
#include <kalman/UnscentedKalmanFilter.hpp>
#include <cmath>
#include <chrono>
#include <cstdio>
#include <cstdlib>

using T = double;
class State : public Kalman::Vector<T, 6> { public: KALMAN_VECTOR(State, T, 6) };
class Control : public Kalman::Vector<T, 2> { public: KALMAN_VECTOR(Control, T, 2) };
class Meas : public Kalman::Vector<T, 3> { public: KALMAN_VECTOR(Meas, T, 3) };

static T wrap(T a) {
    const T pi = M_PI;
    if (a >= -pi && a < pi) return a;
    T w = a - 2 * pi * std::floor((a + pi) / (2 * pi));
    return w >= pi ? w - 2 * pi : w;
}

class Sys : public Kalman::SystemModel<State, Control> {
public:
    T dt = 0.02, r = 0.125, b = 0.5;
    State f(const State& x, const Control& u) const override {
        T i_r = x[3], i_l = x[4], delta = x[5];
        T vl = r * (1.0 - i_l) * u[0];
        T vr = r * (1.0 - i_r) * u[1];
        T v = 0.5 * (vl + vr);
        T omega = (vr - vl) / b;
        T s, c;
        sincos(x[2], &s, &c);
        State y = x;
        y[0] = x[0] + dt * (v * (c + delta * s));
        y[1] = x[1] + dt * (v * (s - delta * c));
        y[2] = wrap(x[2] + dt * omega);
        return y;
    }
};

class Pose : public Kalman::MeasurementModel<State, Meas> {
public:
    Meas h(const State& x) const override {
        Meas z;
        z << x[0], x[1], x[2];
        return z;
    }
};

int main(int argc, char** argv) {
    long steps = argc > 1 ? std::atol(argv[1]) : 300000;
    Sys sys;
    Pose pose;
    Kalman::Covariance<State> q;
    q.setZero();
    q.diagonal() << 1e-4, 1e-4, 1e-4, 1e-5, 1e-5, 1e-5;
    sys.setCovariance(q);
    Kalman::Covariance<Meas> r;
    r.setZero();
    r.diagonal() << 0.01, 0.01, 0.005;
    pose.setCovariance(r);
    Kalman::UnscentedKalmanFilter<State> ukf(1, 2, 0);
    State x0;
    x0 << 0, 0, M_PI / 4, 0, 0, 0;
    ukf.init(x0);
    Kalman::Covariance<State> p0;
    p0.setZero();
    p0.diagonal() << 0.1, 0.1, 0.05, 0.01, 0.01, 0.01;
    ukf.setCovariance(p0);
    Control u;
    u << 16, 17;
    Meas z;
    z << 0.02, 0.01, 0.8;
    T acc = 0;
    auto t0 = std::chrono::steady_clock::now();
    for (long k = 0; k < steps; ++k) {
        ukf.predict(sys, u);
        acc += ukf.update(pose, z)[0];
    }
    auto t1 = std::chrono::steady_clock::now();
    double ns = std::chrono::duration<double, std::nano>(t1 - t0).count() / steps;
    std::printf("mherb: %ld steps, %.3f µs/step (checksum %.17g)\n", steps, ns / 1000, acc);
}
