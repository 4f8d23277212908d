// traad-sweep: a sweep of independent runs (commands) spread over the ranks of an MPI job, handed
// out one at a time as ranks become free (docs/mpi.md).
//
//   mpirun -np K traad-sweep SWEEP_FILE [--logs DIR] [--summary FILE] [--gather FILE]
//                            [--gather-from stdout|done] [--dry-run]
//   mpirun -np K traad-sweep --batch --sim TRAAD_SIM --scenario FILE --vary KEY=V1,V2,... [--vary ...]
//                            [--set KEY=VALUE ...] --gather FILE [--logs DIR] [--summary FILE]
//
// The sweep file has one run a line, whitespace-separated, '#' starts a comment:
//
//   <id> <done> <program> [arguments...]
//
// <id> ([A-Za-z0-9_.=+-], unique) names the run; <done> is the file whose existence means the run
// is complete (figure_eight_rl's <stem>.eval.csv), or '-': then the run is complete once
// DIR/<id>.exit holds 0. A field may be double-quoted ("a b", with \" and \\ inside).
//
// Rank 0 reads the file (and broadcasts it), skips the complete runs (resume), and hands the
// others out in file order, one to each rank that asks; it runs runs itself between answering
// requests, so K ranks run K at a time. Each run is a subprocess started in the working
// directory with stdin from /dev/null, standard output to DIR/<id>.stdout and standard error to
// DIR/<id>.stderr (DIR: --logs, default SWEEP_FILE.logs), its exit status in DIR/<id>.exit; the
// MPI launcher's variables (OMPI_*, PMIX_*, PMI_*) are removed from its environment. A run's
// outputs are its own, so they are the same for any K. At the end rank 0 writes the summary
// (--summary, default SWEEP_FILE.summary.csv: id, status ran|skipped|failed, exit code, rank,
// seconds; file order) and prints a table of the ranks' busy time.
//
// --gather FILE collects the runs' outputs (each run's standard output, or with --gather-from
// done its <done> file) into one CSV, in file order: a CSV whose header is `key,value` becomes one
// row (id, then the values), any other CSV contributes its rows behind an id column; every run
// must have the same header or keys. --batch builds the runs itself: traad-sim (docs/traad-sim.md)
// on one scenario for every combination of the --vary values (the first --vary varies slowest),
// with `--set output=summary` and the --set pairs, ids KEY=V+KEY=V…, and the gathered CSV has a
// column set_KEY per varied key after the id.
//
// Exit status: 0 all runs complete; 1 a run failed (its stderr's end is printed; the others
// still ran); 2 bad input (the message names the flag, or the file, line and field).

#include <mpi.h>

#include <spawn.h>
#include <sys/wait.h>
#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

extern char** environ;

namespace {

namespace fs = std::filesystem;

struct BadInput : std::runtime_error {
    using std::runtime_error::runtime_error;
};

struct Run {
    std::string id;
    std::string done;  // "-": DIR/<id>.exit
    std::vector<std::string> argv;
    std::vector<std::string> labels;  // --batch: the varied values, one per varied key
};

struct Options {
    fs::path sweep;
    fs::path logs;
    fs::path summary;
    fs::path gather;
    bool gather_done = false;
    bool dry_run = false;
    bool batch = false;
    std::string sim;
    std::string scenario;
    std::vector<std::pair<std::string, std::vector<std::string>>> vary;
    std::vector<std::string> sets;
};

[[noreturn]] void bad(const std::string& what) { throw BadInput("traad-sweep: " + what); }

bool valid_id(const std::string& id) {
    return !id.empty() && std::all_of(id.begin(), id.end(), [](char c) {
        return std::isalnum(static_cast<unsigned char>(c)) || std::strchr("_.=+-", c) != nullptr;
    });
}

// The fields of one line: whitespace-separated, double quotes group, '#' outside quotes ends it.
std::vector<std::string> split_fields(const std::string& line, const std::string& where) {
    std::vector<std::string> fields;
    std::string field;
    bool in_field = false, quoted = false;
    for (std::size_t k = 0; k < line.size(); ++k) {
        const char c = line[k];
        if (quoted) {
            if (c == '\\' && k + 1 < line.size() && (line[k + 1] == '"' || line[k + 1] == '\\')) field += line[++k];
            else if (c == '"') quoted = false;
            else field += c;
        } else if (c == '"') {
            quoted = in_field = true;
        } else if (c == '#') {
            break;
        } else if (std::isspace(static_cast<unsigned char>(c))) {
            if (in_field) fields.push_back(field);
            field.clear();
            in_field = false;
        } else {
            field += c;
            in_field = true;
        }
    }
    if (quoted) bad(where + ": unterminated double quote (expected a closing \")");
    if (in_field) fields.push_back(field);
    return fields;
}

std::vector<Run> parse_sweep(const std::string& text, const std::string& name) {
    std::vector<Run> runs;
    std::map<std::string, std::size_t> seen;
    std::istringstream in(text);
    std::string line;
    for (std::size_t number = 1; std::getline(in, line); ++number) {
        const std::string where = name + ":" + std::to_string(number);
        std::vector<std::string> f = split_fields(line, where);
        if (f.empty()) continue;
        if (f.size() < 3)
            bad(where + ": " + std::to_string(f.size()) + " field(s); expected <id> <done> <program> [arguments...]");
        if (!valid_id(f[0])) bad(where + ": id '" + f[0] + "' (expected letters, digits and _ . = + -)");
        if (const auto it = seen.find(f[0]); it != seen.end())
            bad(where + ": id '" + f[0] + "' already used on line " + std::to_string(it->second) + " (expected unique ids)");
        seen[f[0]] = number;
        Run r{f[0], f[1], std::vector<std::string>(f.begin() + 2, f.end()), {}};
        runs.push_back(std::move(r));
    }
    if (runs.empty()) bad(name + ": no runs (expected lines <id> <done> <program> [arguments...])");
    return runs;
}

// --batch: traad-sim on one scenario for every combination of the --vary values.
std::vector<Run> batch_runs(const Options& o) {
    std::vector<Run> runs;
    std::vector<std::size_t> at(o.vary.size(), 0);
    while (true) {
        Run r;
        r.done = "-";
        r.argv = {o.sim, o.scenario, "--set", "output=summary"};
        for (const auto& s : o.sets) r.argv.insert(r.argv.end(), {"--set", s});
        for (std::size_t k = 0; k < o.vary.size(); ++k) {
            const std::string& value = o.vary[k].second[at[k]];
            r.id += (k ? "+" : "") + o.vary[k].first + "=" + value;
            r.argv.insert(r.argv.end(), {"--set", o.vary[k].first + "=" + value});
            r.labels.push_back(value);
        }
        if (!valid_id(r.id)) bad("--vary: run id '" + r.id + "' (values may hold letters, digits and _ . = + -)");
        runs.push_back(std::move(r));
        std::size_t k = o.vary.size();
        while (k > 0 && ++at[k - 1] == o.vary[k - 1].second.size()) at[--k] = 0;
        if (k == 0) break;
    }
    return runs;
}

Options parse_options(int argc, char** argv) {
    Options o;
    for (int k = 1; k < argc; ++k) {
        const std::string arg = argv[k];
        const auto value = [&]() -> std::string {
            if (k + 1 >= argc) bad(arg + " needs a value");
            return argv[++k];
        };
        if (arg == "--logs") o.logs = value();
        else if (arg == "--summary") o.summary = value();
        else if (arg == "--gather") o.gather = value();
        else if (arg == "--gather-from") {
            const std::string from = value();
            if (from != "stdout" && from != "done") bad("--gather-from '" + from + "' (expected stdout or done)");
            o.gather_done = from == "done";
        } else if (arg == "--dry-run") o.dry_run = true;
        else if (arg == "--batch") o.batch = true;
        else if (arg == "--sim") o.sim = value();
        else if (arg == "--scenario") o.scenario = value();
        else if (arg == "--set") {
            const std::string s = value();
            if (s.find('=') == std::string::npos || s.front() == '=') bad("--set '" + s + "' (expected KEY=VALUE)");
            o.sets.push_back(s);
        } else if (arg == "--vary") {
            const std::string s = value();
            const auto eq = s.find('=');
            if (eq == std::string::npos || eq == 0 || eq + 1 == s.size())
                bad("--vary '" + s + "' (expected KEY=V1,V2,...)");
            std::vector<std::string> values;
            std::stringstream list(s.substr(eq + 1));
            for (std::string v; std::getline(list, v, ',');) {
                if (v.empty()) bad("--vary '" + s + "': an empty value (expected KEY=V1,V2,...)");
                values.push_back(v);
            }
            o.vary.emplace_back(s.substr(0, eq), values);
        } else if (!arg.empty() && arg[0] == '-') bad("unknown flag " + arg);
        else if (o.sweep.empty()) o.sweep = arg;
        else bad("a second sweep file '" + arg + "' (expected one)");
    }
    if (o.batch) {
        if (!o.sweep.empty()) bad("--batch takes no sweep file (got '" + o.sweep.string() + "')");
        if (o.sim.empty() || o.scenario.empty()) bad("--batch needs --sim TRAAD_SIM and --scenario FILE");
        if (o.vary.empty()) bad("--batch needs at least one --vary KEY=V1,V2,...");
        if (o.gather.empty()) bad("--batch needs --gather FILE (the CSV of the summaries)");
        if (o.gather_done) bad("--batch gathers standard output (--gather-from done does not apply)");
        if (o.logs.empty()) o.logs = o.gather.string() + ".logs";
        if (o.summary.empty()) o.summary = o.gather.string() + ".summary.csv";
    } else {
        if (o.sweep.empty()) bad("no sweep file (usage: traad-sweep SWEEP_FILE [--logs DIR] [--summary FILE] [--gather FILE])");
        if (!o.sim.empty() || !o.scenario.empty() || !o.vary.empty() || !o.sets.empty())
            bad("--sim, --scenario, --vary and --set belong to --batch");
        if (o.logs.empty()) o.logs = o.sweep.string() + ".logs";
        if (o.summary.empty()) o.summary = o.sweep.string() + ".summary.csv";
    }
    return o;
}

std::string read_file(const fs::path& path) {
    std::ifstream in(path, std::ios::binary);
    if (!in) bad("cannot read '" + path.string() + "'");
    std::ostringstream s;
    s << in.rdbuf();
    return s.str();
}

void write_atomically(const fs::path& path, const std::string& text) {
    const fs::path partial = path.string() + ".partial";
    {
        std::ofstream out(partial, std::ios::binary);
        out << text;
        if (!out) bad("cannot write '" + partial.string() + "'");
    }
    fs::rename(partial, path);
}

bool complete(const Run& r, const fs::path& logs) {
    if (r.done != "-") return fs::exists(r.done);
    std::ifstream in(logs / (r.id + ".exit"));
    int code = -1;
    return in >> code && code == 0;
}

// The environment of a run: ours without the MPI launcher's variables.
std::vector<std::string> child_environment() {
    std::vector<std::string> env;
    for (char** e = environ; *e != nullptr; ++e) {
        const std::string_view v(*e);
        if (v.starts_with("OMPI_") || v.starts_with("PMIX_") || v.starts_with("PMI_")) continue;
        env.emplace_back(v);
    }
    return env;
}

// A started run: its process id and start time.
struct Child {
    pid_t pid = -1;
    std::size_t index = 0;
    std::chrono::steady_clock::time_point start;
};

Child start(const Run& r, std::size_t index, const fs::path& logs) {
    fs::remove(logs / (r.id + ".exit"));
    posix_spawn_file_actions_t actions;
    posix_spawn_file_actions_init(&actions);
    const std::string out = (logs / (r.id + ".stdout")).string(), err = (logs / (r.id + ".stderr")).string();
    posix_spawn_file_actions_addopen(&actions, 0, "/dev/null", O_RDONLY, 0);
    posix_spawn_file_actions_addopen(&actions, 1, out.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    posix_spawn_file_actions_addopen(&actions, 2, err.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    std::vector<char*> argv;
    for (const auto& a : r.argv) argv.push_back(const_cast<char*>(a.c_str()));
    argv.push_back(nullptr);
    static const std::vector<std::string> env_strings = child_environment();
    std::vector<char*> envp;
    for (const auto& e : env_strings) envp.push_back(const_cast<char*>(e.c_str()));
    envp.push_back(nullptr);
    Child c{-1, index, std::chrono::steady_clock::now()};
    const int failed = posix_spawnp(&c.pid, argv[0], &actions, nullptr, argv.data(), envp.data());
    posix_spawn_file_actions_destroy(&actions);
    if (failed != 0) {
        std::ofstream(err, std::ios::app) << "traad-sweep: cannot start '" << r.argv[0] << "': " << std::strerror(failed) << "\n";
        c.pid = -1;
    }
    return c;
}

// The exit code of a finished child (127: could not start; 128 + n: killed by signal n).
int exit_code_of(int status) {
    if (WIFEXITED(status)) return WEXITSTATUS(status);
    if (WIFSIGNALED(status)) return 128 + WTERMSIG(status);
    return 255;
}

// Waits for `c` (blocking, or not when `block` is false). Returns the exit code once it ended.
std::optional<int> finish(const Child& c, const Run& r, const fs::path& logs, bool block) {
    int code = 127;
    if (c.pid > 0) {
        int status = 0;
        const pid_t got = waitpid(c.pid, &status, block ? 0 : WNOHANG);
        if (got == 0) return std::nullopt;
        code = got == c.pid ? exit_code_of(status) : 255;
    }
    std::ofstream(logs / (r.id + ".exit")) << code << "\n";
    return code;
}

double seconds_since(std::chrono::steady_clock::time_point t) {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
}

struct Result {
    std::string status = "skipped";
    int code = 0;
    int rank = -1;
    double seconds = 0.0;
};

// Messages: worker -> 0 (tag kRequest): {index of its finished run or -1, exit code, seconds};
// 0 -> worker (tag kAssign): the index of its next run, or -1 to stop.
constexpr int kRequest = 1, kAssign = 2;

void worker(const std::vector<Run>& runs, const fs::path& logs) {
    double report[3] = {-1.0, 0.0, 0.0};
    while (true) {
        MPI_Send(report, 3, MPI_DOUBLE, 0, kRequest, MPI_COMM_WORLD);
        long long index = -1;
        MPI_Recv(&index, 1, MPI_LONG_LONG, 0, kAssign, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
        if (index < 0) return;
        const auto i = static_cast<std::size_t>(index);
        const Child c = start(runs[i], i, logs);
        const int code = *finish(c, runs[i], logs, true);
        report[0] = static_cast<double>(i);
        report[1] = code;
        report[2] = seconds_since(c.start);
    }
}

std::string tail_of(const fs::path& path, std::size_t lines) {
    std::ifstream in(path);
    std::vector<std::string> all;
    for (std::string line; std::getline(in, line);) all.push_back(line);
    std::string out;
    for (std::size_t k = all.size() > lines ? all.size() - lines : 0; k < all.size(); ++k) out += "    " + all[k] + "\n";
    return out;
}

// Rank 0: hands out the runs in `todo`, runs runs itself in between; fills `results`.
void schedule(const std::vector<Run>& runs, const std::vector<std::size_t>& todo, int ranks, const fs::path& logs,
              std::vector<Result>& results) {
    const auto t0 = std::chrono::steady_clock::now();
    std::size_t next = 0;
    int stopped = 0;
    std::optional<Child> own;
    const auto record = [&](std::size_t i, int code, int rank, double seconds) {
        results[i] = {code == 0 ? "ran" : "failed", code, rank, seconds};
        std::printf("[%7.1f s] %s: %s on rank %d in %.1f s%s\n", seconds_since(t0), runs[i].id.c_str(),
                    code == 0 ? "done" : "FAILED", rank, seconds, code == 0 ? "" : (" (exit " + std::to_string(code) + ")").c_str());
        if (code != 0) std::printf("  end of %s:\n%s", (logs / (runs[i].id + ".stderr")).c_str(), tail_of(logs / (runs[i].id + ".stderr"), 5).c_str());
        std::fflush(stdout);
    };
    while (true) {
        bool busy = false;
        if (!own && next < todo.size()) {
            own = start(runs[todo[next]], todo[next], logs);
            ++next;
            busy = true;
        }
        int flag = 0;
        MPI_Status st;
        MPI_Iprobe(MPI_ANY_SOURCE, kRequest, MPI_COMM_WORLD, &flag, &st);
        if (flag) {
            double report[3];
            MPI_Recv(report, 3, MPI_DOUBLE, st.MPI_SOURCE, kRequest, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
            if (report[0] >= 0.0) record(static_cast<std::size_t>(report[0]), static_cast<int>(report[1]), st.MPI_SOURCE, report[2]);
            long long index = -1;
            if (next < todo.size()) index = static_cast<long long>(todo[next++]);
            else ++stopped;
            MPI_Send(&index, 1, MPI_LONG_LONG, st.MPI_SOURCE, kAssign, MPI_COMM_WORLD);
            busy = true;
        }
        if (own) {
            if (const auto code = finish(*own, runs[own->index], logs, false)) {
                record(own->index, *code, 0, seconds_since(own->start));
                own.reset();
                busy = true;
            }
        }
        if (!own && next >= todo.size() && stopped == ranks - 1) break;
        if (!busy) std::this_thread::sleep_for(std::chrono::milliseconds(2));
    }
}

// One CSV's header and rows, or its key,value pairs as one row.
struct Table {
    std::string header;
    std::vector<std::string> rows;
};

Table read_table(const fs::path& path, const std::string& id) {
    std::ifstream in(path);
    if (!in) bad("--gather: run '" + id + "' has no output '" + path.string() + "'");
    std::vector<std::string> lines;
    for (std::string line; std::getline(in, line);)
        if (!line.empty() && line[0] != '#') lines.push_back(line);
    if (lines.empty()) bad("--gather: run '" + id + "': '" + path.string() + "' is empty (expected a CSV)");
    Table t;
    if (lines[0] == "key,value") {
        std::string row;
        for (std::size_t k = 1; k < lines.size(); ++k) {
            const auto comma = lines[k].find(',');
            if (comma == std::string::npos)
                bad("--gather: run '" + id + "': '" + path.string() + "' line '" + lines[k] + "' (expected key,value)");
            t.header += "," + lines[k].substr(0, comma);
            row += "," + lines[k].substr(comma + 1);
        }
        t.rows.push_back(row);
    } else {
        t.header = "," + lines[0];
        for (std::size_t k = 1; k < lines.size(); ++k) t.rows.push_back("," + lines[k]);
    }
    return t;
}

void gather(const Options& o, const std::vector<Run>& runs) {
    std::string header, body, columns;
    std::string first;
    for (const Run& r : runs) {
        const fs::path source = o.gather_done ? fs::path(r.done) : o.logs / (r.id + ".stdout");
        const Table t = read_table(source, r.id);
        std::string labels;
        for (const auto& l : r.labels) labels += "," + l;
        if (first.empty()) {
            first = r.id;
            header = "id";
            for (const auto& v : o.vary) header += ",set_" + v.first;
            header += t.header;
            columns = t.header;
        } else if (t.header != columns) {
            bad("--gather: run '" + r.id + "' has the columns '" + t.header.substr(1) + "', run '" + first +
                "' others (expected the same in every run)");
        }
        for (const auto& row : t.rows) body += r.id + labels + row + "\n";
    }
    write_atomically(o.gather, header + "\n" + body);
}

int run_sweep(const Options& o, int rank, int ranks) {
    // Rank 0 reads the description and every rank parses the same text.
    std::string text;
    int status = 0;  // 2: bad input on rank 0
    std::string message;
    if (rank == 0) {
        try {
            text = o.batch ? std::string() : read_file(o.sweep);
        } catch (const BadInput& e) {
            status = 2;
            message = e.what();
        }
    }
    MPI_Bcast(&status, 1, MPI_INT, 0, MPI_COMM_WORLD);
    if (status != 0) {
        if (rank == 0) std::cerr << message << "\n";
        return status;
    }
    unsigned long long size = text.size();
    MPI_Bcast(&size, 1, MPI_UNSIGNED_LONG_LONG, 0, MPI_COMM_WORLD);
    text.resize(size);
    if (size > 0) MPI_Bcast(text.data(), static_cast<int>(size), MPI_CHAR, 0, MPI_COMM_WORLD);
    std::vector<Run> runs;
    try {
        runs = o.batch ? batch_runs(o) : parse_sweep(text, o.sweep.string());
        if (rank == 0) fs::create_directories(o.logs);
    } catch (const BadInput& e) {
        if (rank == 0) std::cerr << e.what() << "\n";
        return 2;
    }

    std::vector<std::size_t> todo;
    std::vector<Result> results(runs.size());
    if (rank == 0) {
        for (std::size_t i = 0; i < runs.size(); ++i)
            if (!complete(runs[i], o.logs)) todo.push_back(i);
        std::printf("traad-sweep: %zu runs, %zu complete, %zu to run on %d rank%s\n", runs.size(), runs.size() - todo.size(),
                    todo.size(), ranks, ranks == 1 ? "" : "s");
        if (o.dry_run) {
            for (std::size_t i : todo) {
                std::printf("  %s:", runs[i].id.c_str());
                for (const auto& a : runs[i].argv) std::printf(" %s", a.c_str());
                std::printf("\n");
            }
        }
        std::fflush(stdout);
    }
    if (o.dry_run) {  // the list is printed; nothing runs
        MPI_Barrier(MPI_COMM_WORLD);
        return 0;
    }
    const auto t0 = std::chrono::steady_clock::now();
    if (rank == 0) schedule(runs, todo, ranks, o.logs, results);
    else worker(runs, o.logs);
    const double wall = seconds_since(t0);
    MPI_Barrier(MPI_COMM_WORLD);
    if (rank != 0) return 0;

    // The summary, the busy time per rank, and the gathered CSV.
    std::string csv = "id,status,exit_code,rank,seconds\n";
    std::vector<double> busy(static_cast<std::size_t>(ranks), 0.0);
    std::size_t failed = 0;
    for (std::size_t i = 0; i < runs.size(); ++i) {
        const Result& r = results[i];
        char line[64];
        std::snprintf(line, sizeof line, ",%d,%d,%.3f\n", r.code, r.rank, r.seconds);
        csv += runs[i].id + "," + r.status + line;
        if (r.rank >= 0) busy[static_cast<std::size_t>(r.rank)] += r.seconds;
        failed += r.status == "failed";
    }
    try {
        write_atomically(o.summary, csv);
        double total = 0.0;
        for (double b : busy) total += b;
        std::printf("traad-sweep: %zu ran, %zu failed, %zu skipped in %.1f s on %d rank%s (run time %.1f s, %.0f %% of "
                    "rank time busy); summary %s\n",
                    todo.size() - failed, failed, runs.size() - todo.size(), wall, ranks, ranks == 1 ? "" : "s", total,
                    wall > 0.0 ? 100.0 * total / (wall * ranks) : 0.0, o.summary.c_str());
        for (int k = 0; k < ranks; ++k) std::printf("  rank %d busy %.1f s\n", k, busy[static_cast<std::size_t>(k)]);
        if (!o.gather.empty() && failed == 0) {
            gather(o, runs);
            std::printf("traad-sweep: gathered %zu runs into %s\n", runs.size(), o.gather.c_str());
        }
    } catch (const BadInput& e) {
        std::cerr << e.what() << "\n";
        return 2;
    }
    return failed > 0 ? 1 : 0;
}

}  // namespace

int main(int argc, char** argv) {
    MPI_Init(&argc, &argv);
    int rank = 0, ranks = 1;
    MPI_Comm_rank(MPI_COMM_WORLD, &rank);
    MPI_Comm_size(MPI_COMM_WORLD, &ranks);
    int code = 0;
    try {
        const Options o = parse_options(argc, argv);
        code = run_sweep(o, rank, ranks);
    } catch (const BadInput& e) {
        if (rank == 0) std::cerr << e.what() << "\n";
        code = 2;
    } catch (const std::exception& e) {
        std::cerr << "traad-sweep (rank " << rank << "): " << e.what() << "\n";
        MPI_Abort(MPI_COMM_WORLD, 3);
    }
    // Every rank returns the same status (rank 0's decides).
    MPI_Bcast(&code, 1, MPI_INT, 0, MPI_COMM_WORLD);
    MPI_Finalize();
    return code;
}
