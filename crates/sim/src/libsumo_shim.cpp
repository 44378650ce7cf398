// A C interface to SUMO's C++ library (libsumocpp) for crosswalk's libsumo backend: the
// operations the TraCI backend sends, one call each. Built by build.rs as a shared object
// that the program opens only when the backend is chosen, so a crosswalk that never uses
// it does not load SUMO. Every call returns 0, or -1 with the exception's text in `err`.
#include <libsumo/libsumo.h>
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

using namespace libsumo;

namespace {
void say(char* err, size_t len, const char* what) {
    if (err && len) {
        std::snprintf(err, len, "%s", what);
    }
}

template <typename F>
int guarded(char* err, size_t len, F f) {
    try {
        f();
        return 0;
    } catch (const std::exception& e) {
        say(err, len, e.what());
    } catch (...) {
        say(err, len, "unknown SUMO exception");
    }
    return -1;
}

// Write `text` into `out` (at most `len` bytes with the terminator); -2 when it does not fit.
int put(const std::string& text, char* out, size_t len, char* err, size_t errlen) {
    if (text.size() + 1 > len) {
        say(err, errlen, "result larger than the buffer");
        return -2;
    }
    std::memcpy(out, text.c_str(), text.size() + 1);
    return 0;
}

std::string num(double v) {  // exact: %.17g reads back as the same double
    char b[40];
    std::snprintf(b, sizeof b, "%.17g", v);
    return b;
}

const std::string EGO = "ego";
}  // namespace

extern "C" {

int cw_version(char* out, size_t len, char* err, size_t errlen) {
    std::string v;
    int rc = guarded(err, errlen, [&] {
        auto p = Simulation::getVersion();
        v = p.second + " (TraCI API " + std::to_string(p.first) + ")";
    });
    return rc ? rc : put(v, out, len, err, errlen);
}

int cw_load(int argc, const char** argv, char* err, size_t errlen) {
    std::vector<std::string> args(argv, argv + argc);
    return guarded(err, errlen, [&] { Simulation::load(args); });
}

int cw_step(char* err, size_t errlen) {
    return guarded(err, errlen, [&] { Simulation::step(); });
}

// After the first step: the ego as the client drives it, and the subscriptions each step reads.
int cw_setup_ego(double context_range, char* err, size_t errlen) {
    return guarded(err, errlen, [&] {
        Vehicle::subscribe(EGO, {VAR_POSITION, VAR_SPEED, VAR_ANGLE, VAR_LANE_INDEX});
        Vehicle::subscribeContext(EGO, CMD_GET_VEHICLE_VARIABLE, context_range,
                                  {VAR_POSITION, VAR_SPEED, VAR_ANGLE, VAR_LANE_INDEX, VAR_LENGTH, VAR_WIDTH});
        Simulation::subscribe(std::vector<int>{VAR_COLLIDING_VEHICLES_IDS});
        Vehicle::setSpeedMode(EGO, 0);
        Vehicle::setLaneChangeMode(EGO, 0);
    });
}

int cw_move_vehicle(const char* id, const char* edge, int lane, double x, double y, double angle, int keep, char* err,
                    size_t errlen) {
    return guarded(err, errlen, [&] { Vehicle::moveToXY(id, edge, lane, x, y, angle, keep); });
}

int cw_move_person(const char* id, const char* edge, double x, double y, double angle, int keep, char* err, size_t errlen) {
    return guarded(err, errlen, [&] { Person::moveToXY(id, edge, x, y, angle, keep); });
}

// What a step left, from the subscriptions: the ego (x y angle lane) in `ego4`; the
// vehicles around it, but the ego and those whose id starts with `skip`, as `*nrows` rows
// of 7 numbers in `rows` (x y speed angle lane length width) with their ids in `ids`, a
// line each; the vehicles SUMO reports in a collision in `colliding`, a line each.
// Returns 1 when SUMO no longer reports the ego, -2 when a buffer is too small (then
// `*nrows` is the rows there are; the text buffers are to be grown), else 0 or -1.
int cw_read(const char* skip, double* ego4, double* rows, size_t cap, size_t* nrows, char* ids, size_t idslen, char* colliding,
            size_t collen, char* err, size_t errlen) {
    int status = 0;
    std::string names, crashed;
    int rc = guarded(err, errlen, [&] {
        auto r = Vehicle::getSubscriptionResults(EGO);
        if (r.empty()) {
            status = 1;
            return;
        }
        auto pos = std::dynamic_pointer_cast<TraCIPosition>(r[VAR_POSITION]);
        auto angle = std::dynamic_pointer_cast<TraCIDouble>(r[VAR_ANGLE]);
        auto lane = std::dynamic_pointer_cast<TraCIInt>(r[VAR_LANE_INDEX]);
        ego4[0] = pos ? pos->x : 0.0;
        ego4[1] = pos ? pos->y : 0.0;
        ego4[2] = angle ? angle->value : 90.0;
        ego4[3] = lane ? lane->value : -2147483648.0;
        const size_t skiplen = std::strlen(skip);
        size_t n = 0;
        for (auto& [id, vars] : Vehicle::getContextSubscriptionResults(EGO)) {
            if (id == EGO || id.compare(0, skiplen, skip) == 0) {
                continue;
            }
            if (n < cap) {
                auto get = [&](int v) -> std::shared_ptr<TraCIResult> {
                    auto it = vars.find(v);
                    return it == vars.end() ? nullptr : it->second;
                };
                auto d = [&](int v, double dflt) {
                    auto x = std::dynamic_pointer_cast<TraCIDouble>(get(v));
                    return x ? x->value : dflt;
                };
                auto p = std::dynamic_pointer_cast<TraCIPosition>(get(VAR_POSITION));
                auto l = std::dynamic_pointer_cast<TraCIInt>(get(VAR_LANE_INDEX));
                double* row = rows + 7 * n;
                row[0] = p ? p->x : 0.0;
                row[1] = p ? p->y : 0.0;
                row[2] = d(VAR_SPEED, 0.0);
                row[3] = d(VAR_ANGLE, 90.0);
                row[4] = l ? l->value : -1.0;
                row[5] = d(VAR_LENGTH, 5.0);
                row[6] = d(VAR_WIDTH, 1.8);
            }
            names += id + "\n";
            n++;
        }
        *nrows = n;
        if (n > cap) {
            status = -2;
            return;
        }
        for (auto& id : Simulation::getCollidingVehiclesIDList()) {
            crashed += id + "\n";
        }
    });
    if (rc) {
        return rc;
    }
    if (status) {
        if (status == -2) {
            say(err, errlen, "more vehicles than rows");
        }
        return status;
    }
    rc = put(names, ids, idslen, err, errlen);
    return rc ? rc : put(crashed, colliding, collen, err, errlen);
}

// The network's lanes, a line each: edge index width length allowed(comma-joined) shape(x,y;x,y...)
int cw_lanes(char* out, size_t len, char* err, size_t errlen) {
    std::string text;
    int rc = guarded(err, errlen, [&] {
        for (auto& lane : Lane::getIDList()) {
            if (!lane.empty() && lane[0] == ':') {
                continue;
            }
            std::string allowed;
            for (auto& a : Lane::getAllowed(lane)) {
                allowed += (allowed.empty() ? "" : ",") + a;
            }
            std::string shape;
            for (auto& p : Lane::getShape(lane).value) {
                shape += (shape.empty() ? "" : ";") + num(p.x) + "," + num(p.y);
            }
            text += Lane::getEdgeID(lane) + "\t" + lane + "\t" + num(Lane::getWidth(lane)) + "\t" + num(Lane::getLength(lane)) + "\t" + allowed +
                    "\t" + shape + "\n";
        }
    });
    return rc ? rc : put(text, out, len, err, errlen);
}

int cw_close(char* err, size_t errlen) {
    return guarded(err, errlen, [&] { Simulation::close(); });
}
}
