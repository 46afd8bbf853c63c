// tl_scr: an SCR-compatible robot for stock TORCS 1.3.7, written for torcs-lerobot.
//
// Interface 0 is the SCR server: it identifies a UDP client (`SCR(init a1 .. a19)` ->
// `***identified***`), sends the full SCR state every control step (20 ms of race time) plus our
// `(poses x y z yaw ...)` and `(raceTime t)` fields, applies the reply, keeps the focus sensor and
// its cooldown itself (stock car.h has no _focusCmd), answers `meta 1` with `***restart***` and
// exits the process (the launcher relaunches), and sends `***shutdown***` when the race ends.
// Interfaces 1..9 are traffic cars driving a scripted speed and lane offset.
//
// Configuration comes from the environment, so several TORCS instances run side by side:
//   TL_SCR_PORT        UDP port of the SCR server on 127.0.0.1 (default 3001)
//   TL_SCR_HOST        address to bind (default 127.0.0.1)
//   TL_SCR_TIMEOUT_US  wait for a client reply per step; 0 = lock-step (default 10000, as SCR)
//   TL_SCR_PLAN        scenario file written by the launcher (see read_plan); optional
//   TL_SCR_FRAME       camera mode (TORCS in GUI mode, started by tl_gui.so): a shared-memory file
//                      (/dev/shm) the launcher created, kFrameHeader bytes then TL_SCR_FRAME_WIDTH x
//                      TL_SCR_FRAME_HEIGHT RGB pixels; see render_frame
//   TL_SCR_FRAME_EVERY render a frame every n-th state sent to the client (default 1: each one)
#include <arpa/inet.h>
#include <dlfcn.h>
#include <fcntl.h>
#include <math.h>
#include <netinet/in.h>
#include <poll.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/prctl.h>
#include <sys/mman.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <string>
#include <vector>

#include <GL/gl.h>

#include <car.h>
#include <raceman.h>
#include <robot.h>
#include <robottools.h>
#include <tgf.h>
#include <track.h>

namespace {

constexpr int kInterfaces = 10;
constexpr int kTrackRays = 19;
constexpr int kFocusRays = 5;
constexpr int kOpponentSectors = 36;
constexpr double kRange = 200.0;          // m, rangefinder and opponent sensor range
constexpr double kFocusCooldown = 1.0;    // s of race time between two valid focus readings
constexpr double kEdgeSpacing = 1.0;      // m between samples of the track edges
constexpr double kWindow = 220.0;         // m along the track searched for the ray's exit
constexpr int kRestartExitCode = 3;       // the launcher relaunches on this status
const char* kRestart = "***restart***";
const char* kShutdown = "***shutdown***";
const char* kIdentified = "***identified***";

// ---------------------------------------------------------------- scenario plan (launcher file)
struct LaneChange {
  double at_s, at_time, lateral, speed;  // NaN = not given
};

struct CarPlan {
  double spawn_s = 0, spawn_lateral = 0, spawn_speed = 0;  // where the car is at the hand-over
  double target_speed = 0, lateral = 0;                      // traffic: what it drives after it
  std::vector<LaneChange> changes;
};

struct Plan {
  double handover = -1e9;  // race time (s) at which the client takes over; SCR default: at once
  CarPlan cars[kInterfaces];
};

Plan plan;

// File format, one record per line, numbers in SI units, `nan` for "not given":
//   handover <race time>
//   car <index> <spawn_s> <spawn_lateral> <spawn_speed> <target_speed> <lateral> <n> [<at_s> <at_time> <lateral> <speed>]*n
void read_plan() {
  const char* path = getenv("TL_SCR_PLAN");
  if (path == nullptr || *path == 0) return;
  FILE* file = fopen(path, "r");
  if (file == nullptr) {
    fprintf(stderr, "tl_scr: cannot read TL_SCR_PLAN=%s\n", path);
    exit(1);
  }
  char key[32];
  while (fscanf(file, "%31s", key) == 1) {
    if (strcmp(key, "handover") == 0) {
      if (fscanf(file, "%lf", &plan.handover) != 1) break;
    } else if (strcmp(key, "car") == 0) {
      int index, n;
      CarPlan car;
      if (fscanf(file, "%d %lf %lf %lf %lf %lf %d", &index, &car.spawn_s, &car.spawn_lateral, &car.spawn_speed,
                 &car.target_speed, &car.lateral, &n) != 7 || index < 0 || index >= kInterfaces) break;
      for (int i = 0; i < n; i++) {
        LaneChange c;
        if (fscanf(file, "%lf %lf %lf %lf", &c.at_s, &c.at_time, &c.lateral, &c.speed) != 4) break;
        car.changes.push_back(c);
      }
      plan.cars[index] = car;
    }
  }
  fclose(file);
}

// ---------------------------------------------------------------- track edges and ray casts
// Both main-track edges sampled every ~1 m along the centreline, in TORCS's world frame, as
// polylines: point i and the step to point i + 1 (the last point repeats the first).
struct Edge {
  std::vector<double> x, y, dx, dy;
};

struct Edges {
  int n = 0;
  double ds = 1.0;
  Edge side[2];  // left, right
};

Edges edges;
tTrack* track = nullptr;

tTrackSeg* first_segment(tTrack* t) { return t->seg->next; }  // t->seg is the last segment

void sample_edges(tTrack* t) {
  edges.n = (int)ceil(t->length / kEdgeSpacing);
  edges.ds = t->length / edges.n;
  for (Edge& e : edges.side) {
    e.x.assign(edges.n + 1, 0.0); e.y.assign(edges.n + 1, 0.0);
    e.dx.assign(edges.n, 0.0); e.dy.assign(edges.n, 0.0);
  }
  tTrackSeg* seg = first_segment(t);
  for (int i = 0; i <= edges.n; i++) {
    double s = fmod(i * edges.ds, t->length);
    while (s < seg->lgfromstart) seg = seg->prev;
    while (s >= seg->lgfromstart + seg->length && seg->next != first_segment(t)) seg = seg->next;
    tTrkLocPos p;
    p.seg = seg;
    double along = s - seg->lgfromstart;
    p.toStart = seg->type == TR_STR ? along : along / seg->radius;
    for (int side = 0; side < 2; side++) {
      tdble x, y;
      p.toRight = side == 0 ? seg->width : 0.0;
      RtTrackLocal2Global(&p, &x, &y, TR_TORIGHT);
      edges.side[side].x[i] = x;
      edges.side[side].y[i] = y;
    }
  }
  for (Edge& e : edges.side) {
    for (int i = 0; i < edges.n; i++) {
      e.dx[i] = e.x[i + 1] - e.x[i];
      e.dy[i] = e.y[i + 1] - e.y[i];
    }
  }
}

// Nearest crossing of the ray (x, y) + t (dx, dy), t in [0, best), with edge steps [from, to).
double cross_edge(const Edge& e, int from, int to, double x, double y, double dx, double dy, double best) {
  for (int i = from; i < to; i++) {
    const double ax = e.x[i] - x, ay = e.y[i] - y, bx = e.dx[i], by = e.dy[i];
    const double denom = dx * by - dy * bx;
    if (denom == 0.0) continue;
    const double t = (ax * by - ay * bx) / denom, u = (ax * dy - ay * dx) / denom;
    if (t >= 0.0 && t < best && u >= 0.0 && u <= 1.0) best = t;
  }
  return best;
}

// Distance from (x, y) along world direction `dir` to the first crossing of a track edge
// within kWindow metres of track around station `s` (kRange when none).
double ray_to_edge(double x, double y, double dir, double s) {
  const double dx = cos(dir), dy = sin(dir);
  const int half = std::min((int)(kWindow / edges.ds), edges.n / 2);
  const int centre = std::min(std::max((int)(s / edges.ds), 0), edges.n - 1);
  int from = centre - half, to = centre + half;  // may run past either end of the loop
  double best = kRange;
  for (const Edge& e : edges.side) {
    best = cross_edge(e, std::max(from, 0), std::min(to, edges.n), x, y, dx, dy, best);
    if (from < 0) best = cross_edge(e, edges.n + from, edges.n, x, y, dx, dy, best);
    if (to > edges.n) best = cross_edge(e, 0, to - edges.n, x, y, dx, dy, best);
  }
  return best;
}

double wrap_pi(double a) {
  a = fmod(a + M_PI, 2.0 * M_PI);
  if (a <= 0.0) a += 2.0 * M_PI;
  return a - M_PI;
}

// ---------------------------------------------------------------- low-level car control
// The automatic gearbox of our traffic cars and of the ego before the hand-over.
int automatic_gear(tCarElt* car) {
  if (car->_gear <= 0) return 1;
  const double wheel = car->_wheelRadius(REAR_RGT);
  auto top_speed = [&](int gear) { return car->_enginerpmRedLine / car->_gearRatio[gear + car->_gearOffset] * wheel; };
  const int highest = car->_gearNb - 1 - car->_gearOffset;
  if (car->_gear < highest && car->_speed_x > 0.92 * top_speed(car->_gear)) return car->_gear + 1;
  if (car->_gear > 1 && car->_speed_x < 0.92 * top_speed(car->_gear - 1) - 3.0) return car->_gear - 1;
  return car->_gear;
}

// Follow lane offset `lateral` (m, + = left) at `speed` (m/s), with a feed-forward acceleration.
void drive_lane(tCarElt* car, double lateral, double speed, double feed_forward) {
  const double v = car->_speed_x;
  const double heading_error = wrap_pi(RtTrackSideTgAngleL(&car->_trkPos) - car->_yaw);
  const double delta = heading_error + atan2(1.0 * (lateral - car->_trkPos.toMiddle), fabs(v) + 2.0);
  car->_steerCmd = fmax(-1.0, fmin(1.0, delta / car->_steerLock));
  const double push = feed_forward / 6.0 + 0.5 * (speed - v) + 0.1;
  car->_accelCmd = fmax(0.0, fmin(1.0, push));
  car->_brakeCmd = speed - v < -1.0 ? fmin(1.0, 0.3 * (v - speed - 1.0)) : 0.0;
  car->_gearCmd = automatic_gear(car);
  car->_clutchCmd = 0.0;
}

// ---------------------------------------------------------------- per-car state
struct Runner {
  bool started = false;
  double first_dist = 0, last_dist = 0, travelled = 0;  // m along the track since the first drive
  double handover_travelled = 0;
  size_t next_change = 0;
  double lateral = 0, speed = 0;
};

Runner runners[kInterfaces];

// Distance along the track since the first call, corrected for the start-line wrap.
void track_progress(Runner& r, tCarElt* car) {
  const double d = car->_distFromStartLine;
  if (!r.started) {
    r.started = true;
    r.first_dist = r.last_dist = d;
  }
  double delta = d - r.last_dist;
  if (delta < -0.5 * track->length) delta += track->length;
  if (delta > 0.5 * track->length) delta -= track->length;
  r.travelled += delta;
  r.last_dist = d;
}

// Before the hand-over every car of ours accelerates uniformly from the grid so that it reaches
// its spawn (s, lateral, speed) at the hand-over time: a rolling start.
void drive_run_up(int index, tCarElt* car, double time) {
  const CarPlan& p = plan.cars[index];
  if (time < 0.0 || plan.handover <= 0.0) {
    car->_brakeCmd = 1.0; car->_accelCmd = 0.0; car->_gearCmd = 0; car->_steerCmd = 0.0;
    return;
  }
  // Reference: from s = spawn_s - spawn_speed * handover / 2 at rest to the spawn at the hand-over.
  // Feedback on the absolute position also corrects where the starting grid put the car.
  const double accel = p.spawn_speed / plan.handover;
  const double s_ref = p.spawn_s - 0.5 * p.spawn_speed * plan.handover + 0.5 * accel * time * time;
  const Runner& r = runners[index];
  const double laps = round((s_ref - r.first_dist) / track->length);
  const double position = r.first_dist + laps * track->length + r.travelled;
  drive_lane(car, p.spawn_lateral, accel * time + 0.8 * (s_ref - position), accel);
}

void drive_traffic(int index, tCarElt* car, tSituation* s) {
  Runner& r = runners[index];
  const CarPlan& p = plan.cars[index];
  track_progress(r, car);
  if (s->currentTime < plan.handover) {
    drive_run_up(index, car, s->currentTime);
    r.handover_travelled = r.travelled;
    r.lateral = p.lateral;
    r.speed = p.target_speed;
    return;
  }
  const double since = s->currentTime - plan.handover;
  const double position = p.spawn_s + (r.travelled - r.handover_travelled);
  while (r.next_change < p.changes.size()) {
    const LaneChange& c = p.changes[r.next_change];
    const bool due = (!isnan(c.at_s) && position >= c.at_s) || (!isnan(c.at_time) && since >= c.at_time);
    if (!due) break;
    r.lateral = c.lateral;
    if (!isnan(c.speed)) r.speed = c.speed;
    r.next_change++;
  }
  drive_lane(car, r.lateral, r.speed, 0.0);
}

// ---------------------------------------------------------------- camera frames (GUI mode only)
// The frame of a state is drawn right before the state is sent, from the very car positions the
// state reports: we ask TORCS's graphics module (ssggraph, loaded by the race engine in GUI mode)
// to draw the scene into the back buffer and read it back before anything swaps it. TORCS itself
// draws nothing meanwhile (tl_gui.so puts the race engine in its no-display mode), so each frame
// costs one render and the simulation is not paced to the wall clock.
//
// Shared-memory layout: uint64 state index (0 = the first state sent to the client), float64 race
// time, then height rows of width RGB pixels, bottom row first (OpenGL's order).
constexpr size_t kFrameHeader = 16;

struct Camera {
  bool enabled = false;
  int width = 0, height = 0, every = 1;
  unsigned char* shared = nullptr;  // the mapped file
  tRmInfo* race_engine = nullptr;
};

Camera camera;

void open_camera() {
  const char* path = getenv("TL_SCR_FRAME");
  if (path == nullptr || *path == 0) return;
  camera.width = atoi(getenv("TL_SCR_FRAME_WIDTH") ? getenv("TL_SCR_FRAME_WIDTH") : "0");
  camera.height = atoi(getenv("TL_SCR_FRAME_HEIGHT") ? getenv("TL_SCR_FRAME_HEIGHT") : "0");
  const char* every = getenv("TL_SCR_FRAME_EVERY");
  camera.every = std::max(1, every ? atoi(every) : 1);
  const size_t size = kFrameHeader + (size_t)camera.width * camera.height * 3;
  const int fd = open(path, O_RDWR);
  struct stat st{};
  if (fd < 0 || fstat(fd, &st) != 0 || (size_t)st.st_size != size || camera.width <= 0 || camera.height <= 0) {
    fprintf(stderr, "tl_scr: TL_SCR_FRAME=%s must be an existing file of %zu bytes (%dx%d RGB + header)\n", path,
            size, camera.width, camera.height);
    exit(1);
  }
  void* mapped = mmap(nullptr, size, PROT_READ | PROT_WRITE, MAP_SHARED, fd, 0);
  close(fd);
  // The race engine's global state, exported by libraceengine: its graphics interface draws the scene.
  tRmInfo** race_engine = (tRmInfo**)dlsym(RTLD_DEFAULT, "ReInfo");
  if (mapped == MAP_FAILED || race_engine == nullptr || *race_engine == nullptr) {
    fprintf(stderr, "tl_scr: camera mode needs TORCS in GUI mode (tl_gui.so) and a mappable TL_SCR_FRAME\n");
    exit(1);
  }
  camera.shared = (unsigned char*)mapped;
  camera.race_engine = *race_engine;
  camera.enabled = true;
}

void render_frame(uint64_t state_index, double race_time) {
  tRmInfo* re = camera.race_engine;
  re->_reGraphicItf.refresh(re->s);
  glReadBuffer(GL_BACK);
  glPixelStorei(GL_PACK_ALIGNMENT, 1);
  glPixelStorei(GL_PACK_ROW_LENGTH, 0);
  glReadPixels(0, 0, camera.width, camera.height, GL_RGB, GL_UNSIGNED_BYTE, camera.shared + kFrameHeader);
  memcpy(camera.shared, &state_index, sizeof(state_index));
  memcpy(camera.shared + sizeof(state_index), &race_time, sizeof(race_time));
}

// ---------------------------------------------------------------- the SCR server (interface 0)
struct Server {
  int fd = -1;
  sockaddr_in client{};
  bool identified = false, shut_down = false;
  long timeout_us = 10000;
  pid_t parent = 0;
  double angles[kTrackRays];
  double dist_raced = 0, last_dist = -1;
  int focus_cmd = 360;
  double focus_ready = -1e9;
  uint64_t states_sent = 0;
  std::string message;
};

Server server;

void send_text(const char* text) {
  sendto(server.fd, text, strlen(text) + 1, 0, (sockaddr*)&server.client, sizeof(server.client));
}

// Wait for a datagram; `timeout_us` < 0 waits for ever. Exits when the launching process is gone,
// so a killed Python side never leaves a TORCS behind.
int receive(char* buffer, int size, long timeout_us, sockaddr_in* from) {
  long waited = 0;
  while (true) {
    long slice = timeout_us < 0 ? 1000000 : fmin(timeout_us - waited, 1000000);
    pollfd pfd{server.fd, POLLIN, 0};
    int ready = poll(&pfd, 1, (int)ceil(slice / 1000.0));
    if (ready > 0) {
      socklen_t len = sizeof(*from);
      int n = recvfrom(server.fd, buffer, size - 1, 0, (sockaddr*)from, &len);
      if (n < 0) return -1;
      buffer[n] = 0;
      return n;
    }
    if (getppid() != server.parent) _exit(1);
    waited += slice;
    if (timeout_us >= 0 && waited >= timeout_us) return -1;
  }
}

void open_server() {
  const char* port_text = getenv("TL_SCR_PORT");
  const char* host = getenv("TL_SCR_HOST");
  const char* timeout_text = getenv("TL_SCR_TIMEOUT_US");
  const int port = port_text ? atoi(port_text) : 3001;
  if (timeout_text) server.timeout_us = atol(timeout_text);
  if (server.timeout_us == 0) server.timeout_us = -1;  // lock-step
  server.fd = socket(AF_INET, SOCK_DGRAM, 0);
  sockaddr_in address{};
  address.sin_family = AF_INET;
  address.sin_port = htons(port);
  if (inet_pton(AF_INET, host ? host : "127.0.0.1", &address.sin_addr) != 1 ||
      bind(server.fd, (sockaddr*)&address, sizeof(address)) < 0) {
    fprintf(stderr, "tl_scr: cannot bind UDP %s:%d (in use? set TL_SCR_PORT)\n", host ? host : "127.0.0.1", port);
    exit(1);
  }
  printf("tl_scr: listening on %s:%d\n", host ? host : "127.0.0.1", port);
  fflush(stdout);
}

// Block until a client sends `SCR...(init a1 .. a19)`; malformed angles fall back to -90 + 10 i.
void identify() {
  char buffer[1024];
  sockaddr_in from{};
  while (true) {
    if (receive(buffer, sizeof(buffer), -1, &from) < 3 || strncmp(buffer, "SCR", 3) != 0) continue;
    const char* init = strstr(buffer, "(init");
    int parsed = 0;
    if (init) {
      const char* p = init + 5;
      char* end;
      for (; parsed < kTrackRays; parsed++) {
        double a = strtod(p, &end);
        if (end == p) break;
        server.angles[parsed] = a;
        p = end;
      }
    }
    if (parsed != kTrackRays) for (int i = 0; i < kTrackRays; i++) server.angles[i] = -90.0 + 10.0 * i;
    server.client = from;
    send_text(kIdentified);
    server.identified = true;
    return;
  }
}

void add_field(const char* name, const double* values, int n) {
  char number[32];
  server.message += '(';
  server.message += name;
  for (int i = 0; i < n; i++) {
    snprintf(number, sizeof(number), " %g", values[i]);
    server.message += number;
  }
  server.message += ')';
}

void add_field(const char* name, double value) { add_field(name, &value, 1); }

// Our cars in plan order (ego first), then any other robots: the order of the `poses` field.
std::vector<tCarElt*> cars_in_pose_order(tCarElt* ego, tSituation* s) {
  std::vector<tCarElt*> ordered(1, ego), ours(kInterfaces, nullptr), others;
  for (int i = 0; i < s->_ncars; i++) {
    tCarElt* c = s->cars[i];
    if (c == ego) continue;
    if (strcmp(c->_modName, "tl_scr") == 0 && c->_driverIndex < kInterfaces) ours[c->_driverIndex] = c;
    else others.push_back(c);
  }
  for (tCarElt* c : ours) if (c) ordered.push_back(c);
  ordered.insert(ordered.end(), others.begin(), others.end());
  return ordered;
}

void build_state(tCarElt* car, tSituation* s) {
  const double x = car->_pos_X, y = car->_pos_Y, yaw = car->_yaw;
  const double to_middle = car->_trkPos.toMiddle, width = car->_trkPos.seg->width;
  const double track_pos = to_middle / (0.5 * width);
  const double dist = car->_distFromStartLine;
  if (server.last_dist >= 0) {
    double delta = dist - server.last_dist;
    if (delta < -0.5 * track->length) delta += track->length;
    if (delta > 0.5 * track->length) delta -= track->length;
    server.dist_raced += delta;
  }
  server.last_dist = dist;

  double opponents[kOpponentSectors];
  for (double& o : opponents) o = kRange;
  for (int i = 0; i < s->_ncars; i++) {
    tCarElt* other = s->cars[i];
    if (other == car || (other->_state & RM_CAR_STATE_NO_SIMU)) continue;
    const double dx = other->_pos_X - x, dy = other->_pos_Y - y, d = hypot(dx, dy);
    if (d >= kRange) continue;
    const double relative = wrap_pi(yaw - atan2(dy, dx)) * 180.0 / M_PI;
    const int sector = (int)fmin(kOpponentSectors - 1, fmax(0.0, floor((180.0 + relative) / 10.0)));
    opponents[sector] = fmin(opponents[sector], d);
  }

  const bool on_track = fabs(track_pos) <= 1.0;
  double ranges[kTrackRays], focus[kFocusRays];
  for (int i = 0; i < kTrackRays; i++)
    ranges[i] = on_track ? ray_to_edge(x, y, yaw - server.angles[i] * M_PI / 180.0, dist) : -1.0;
  const bool focus_valid = on_track && abs(server.focus_cmd) <= 90 && s->currentTime >= server.focus_ready;
  if (focus_valid) server.focus_ready = s->currentTime + kFocusCooldown;
  for (int i = 0; i < kFocusRays; i++)
    focus[i] = focus_valid ? ray_to_edge(x, y, yaw - (server.focus_cmd + i - 2) * M_PI / 180.0, dist) : -1.0;

  double spin[4];
  for (int i = 0; i < 4; i++) spin[i] = car->_wheelSpinVel(i);  // FR, FL, RR, RL: TORCS's order

  server.message.clear();
  add_field("angle", wrap_pi(RtTrackSideTgAngleL(&car->_trkPos) - yaw));
  add_field("curLapTime", car->_curLapTime);
  add_field("damage", car->_dammage);
  add_field("distFromStart", dist);
  add_field("distRaced", server.dist_raced);
  add_field("fuel", car->_fuel);
  add_field("gear", car->_gear);
  add_field("lastLapTime", car->_lastLapTime);
  add_field("opponents", opponents, kOpponentSectors);
  add_field("racePos", car->_pos);
  add_field("rpm", car->_enginerpm * 10.0);
  add_field("speedX", car->_speed_x * 3.6);
  add_field("speedY", car->_speed_y * 3.6);
  add_field("speedZ", car->_speed_z * 3.6);
  add_field("track", ranges, kTrackRays);
  add_field("trackPos", track_pos);
  add_field("wheelSpinVel", spin, 4);
  add_field("z", car->_pos_Z - RtTrackHeightL(&car->_trkPos));
  add_field("focus", focus, kFocusRays);
  add_field("raceTime", s->currentTime);  // TORCS calls robots every 20 or 22 ms: the true clock
  std::vector<double> poses;
  for (tCarElt* c : cars_in_pose_order(car, s)) {
    poses.insert(poses.end(), {c->_pos_X, c->_pos_Y, c->_pos_Z, wrap_pi(c->_yaw)});
  }
  add_field("poses", poses.data(), (int)poses.size());
}

// `(accel a)(brake b)(gear g)(steer s)(clutch c)(focus f)(meta m)` in any order; SCR defaults,
// except that a missing focus is no focus request (as the SCR C++ client's default of 360).
struct Action {
  double accel = 0, brake = 0, gear = 1, steer = 0, clutch = 0, focus = 360, meta = 0;
};

Action parse_action(const char* text) {
  Action a;
  for (const char* p = strchr(text, '('); p; p = strchr(p + 1, '(')) {
    char name[16];
    int used = 0;
    if (sscanf(p + 1, "%15s%n", name, &used) != 1) continue;
    double value = strtod(p + 1 + used, nullptr);
    if (!strcmp(name, "accel")) a.accel = value;
    else if (!strcmp(name, "brake")) a.brake = value;
    else if (!strcmp(name, "gear")) a.gear = value;
    else if (!strcmp(name, "steer")) a.steer = value;
    else if (!strcmp(name, "clutch")) a.clutch = value;
    else if (!strcmp(name, "focus")) a.focus = value;
    else if (!strcmp(name, "meta")) a.meta = value;
  }
  return a;
}

Action last_action;

void drive_ego(tCarElt* car, tSituation* s) {
  track_progress(runners[0], car);
  if (s->currentTime < plan.handover) {
    drive_run_up(0, car, s->currentTime);
    return;
  }
  build_state(car, s);
  if (camera.enabled && server.states_sent % camera.every == 0) render_frame(server.states_sent, s->currentTime);
  server.states_sent++;
  send_text(server.message.c_str());
  char buffer[1024];
  sockaddr_in from{};
  int n = receive(buffer, sizeof(buffer), server.timeout_us, &from);
  if (n > 0 && strncmp(buffer, "SCR", 3) != 0) {
    last_action = parse_action(buffer);
  } else if (n <= 0) {
    printf("Timeout for client answer\n");
    fflush(stdout);
  }
  if (last_action.meta == 1) {
    send_text(kRestart);
    fflush(stdout);
    _exit(kRestartExitCode);
  }
  server.focus_cmd = (int)lround(last_action.focus);
  car->_steerCmd = fmax(-1.0, fmin(1.0, last_action.steer));
  car->_accelCmd = fmax(0.0, fmin(1.0, last_action.accel));
  car->_brakeCmd = fmax(0.0, fmin(1.0, last_action.brake));
  car->_clutchCmd = fmax(0.0, fmin(1.0, last_action.clutch));
  car->_gearCmd = (int)lround(last_action.gear);
}

void shut_down() {
  if (server.identified && !server.shut_down) send_text(kShutdown);
  server.shut_down = true;
  // In GUI mode TORCS would go on to its results menus and wait for key presses: end here instead,
  // as the headless race engine does after a race.
  if (camera.enabled) _exit(0);
}

// ---------------------------------------------------------------- TORCS robot interface
void new_track(int index, tTrack* t, void* car_handle, void** car_parameters, tSituation* s) {
  (void)car_handle; (void)s;
  *car_parameters = nullptr;  // the car's own default set-up
  if (track != t) {
    track = t;
    sample_edges(t);
  }
  if (index == 0) read_plan();
}

void new_race(int index, tCarElt* car, tSituation* s) {
  (void)car; (void)s;
  runners[index] = Runner{};
  if (index != 0) return;
  server.parent = getppid();
  prctl(PR_SET_PDEATHSIG, SIGKILL);  // die with the launcher
  if (getppid() != server.parent) _exit(1);
  open_server();
  open_camera();
  identify();
}

void drive(int index, tCarElt* car, tSituation* s) {
  if (index == 0) drive_ego(car, s);
  else drive_traffic(index, car, s);
}

void end_race(int index, tCarElt* car, tSituation* s) {
  (void)car; (void)s;
  if (index == 0) shut_down();
}

void shutdown_robot(int index) {
  if (index == 0) shut_down();
}

int init_interface(int index, void* pt) {
  tRobotItf* itf = (tRobotItf*)pt;
  itf->rbNewTrack = new_track;
  itf->rbNewRace = new_race;
  itf->rbDrive = drive;
  itf->rbPitCmd = nullptr;
  itf->rbEndRace = end_race;
  itf->rbShutdown = shutdown_robot;
  itf->index = index;
  return 0;
}

char names[kInterfaces][32];

}  // namespace

extern "C" int tl_scr(tModInfo* info) {
  memset(info, 0, kInterfaces * sizeof(tModInfo));
  for (int i = 0; i < kInterfaces; i++) {
    snprintf(names[i], sizeof(names[i]), i == 0 ? "tl_scr ego" : "tl_scr traffic %d", i);
    info[i].name = names[i];
    info[i].desc = (char*)(i == 0 ? "SCR server for torcs-lerobot" : "scripted traffic for torcs-lerobot");
    info[i].fctInit = init_interface;
    info[i].gfId = ROB_IDENT;
    info[i].index = i;
  }
  return 0;
}
