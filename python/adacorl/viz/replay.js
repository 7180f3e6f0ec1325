// adacorl episode replay: draws the kitchen of one episode's frames as SVG and steps or
// plays through them. Data: a <script type="application/json" class="replay-data"> next
// to each <div class="replay"> container (written by adacorl.viz.report).
(function () {
  "use strict";
  const NS = "http://www.w3.org/2000/svg";
  const COLORS = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b",
    "#e377c2", "#7f7f7f", "#bcbd22", "#17becf"];

  function el(tag, attrs, parent) {
    const e = document.createElementNS(NS, tag);
    for (const k in attrs) e.setAttribute(k, attrs[k]);
    if (parent) parent.appendChild(e);
    return e;
  }

  // A task without a kitchen layout: each step's states by name, the current one marked.
  function StateView(root, data) {
    const stage = root.querySelector(".replay-stage");
    const table = document.createElement("table");
    table.className = "state-replay";
    table.innerHTML = "<thead><tr><th>t</th><th>time (s)</th><th>human state</th>" +
      "<th>robot state</th><th>environment</th><th>human action</th><th>robot action</th>" +
      "<th>reward</th></tr></thead>";
    const body = document.createElement("tbody");
    const rows = data.frames.map((f) => {
      const tr = document.createElement("tr");
      const cells = [f.t, f.time_s, f.human_state, f.robot_state, f.env,
        f.human_action || "-", (f.robot_action || "-") + (f.stop ? " (safety stop)" : ""),
        f.reward === undefined ? "" : f.reward];
      for (const v of cells) {
        const td = document.createElement("td");
        td.textContent = String(v);
        tr.appendChild(td);
      }
      body.appendChild(tr);
      return tr;
    });
    table.appendChild(body);
    const wrap = document.createElement("div");
    wrap.className = "state-replay-wrap";
    wrap.appendChild(table);
    stage.appendChild(wrap);
    let current = null;
    return function (f) {
      if (current) current.classList.remove("current");
      current = rows[f.t];
      current.classList.add("current");
      wrap.scrollTop = Math.max(0, current.offsetTop - wrap.clientHeight / 2);
    };
  }

  function Replay(root, data) {
    if (data.layout.kind === "states") {
      Controls(root, data, StateView(root, data));
      return;
    }
    const L = data.layout, cell = 72, pad = 12, tableH = 120;
    const W = L.cols * cell + 2 * pad, H = tableH + L.rows * cell + 2 * pad;
    const svg = el("svg", { viewBox: `0 0 ${W} ${H}`, width: W, height: H, class: "kitchen" });
    root.querySelector(".replay-stage").appendChild(svg);
    // The table along the top, the robot's side beyond it; the human's grid below.
    el("rect", { x: pad, y: pad, width: L.cols * cell, height: tableH - 16, class: "table" }, svg);
    const gridY = pad + tableH;
    const stop = el("g", {}, svg);
    for (let r = 0; r < L.rows; r++) {
      for (let c = 0; c < L.cols; c++) {
        el("rect", { x: pad + c * cell, y: gridY + r * cell, width: cell, height: cell,
          class: "cell" }, svg);
      }
    }
    for (const b of L.blocked) {
      el("rect", { x: pad + b[1] * cell, y: gridY + b[0] * cell, width: cell, height: cell,
        class: "blocked" }, svg);
    }
    for (const m of L.landmarks) {
      const t = el("text", { x: pad + (m.c + 0.5) * cell, y: gridY + m.r * cell + 12,
        class: "landmark" }, svg);
      t.textContent = m.name;
    }
    const Y = L.joints[0], R = L.joints[1], Hh = L.joints[2];
    const armX = (q) => pad + ((q[0] + 0.5) / Y) * L.cols * cell;
    const armY = (q) => pad + 8 + (q[1] / Math.max(1, R - 1)) * (tableH - 34);
    // A pose "at_X" marks the place of X (a cup): filled once the progress holds X.
    const marks = {};
    for (const name in L.poses) {
      const q = L.poses[name];
      marks[name] = el("circle", { cx: armX(q), cy: armY(q), r: 8, class: "pose" }, svg);
      const t = el("text", { x: armX(q), y: armY(q) + 18, class: "pose-label" }, svg);
      t.textContent = name;
    }
    const base = [pad + (L.cols * cell) / 2, pad];
    const arm = el("line", { x1: base[0], y1: base[1], class: "arm" }, svg);
    const hand = el("circle", { r: 9, class: "hand" }, svg);
    const human = el("circle", { r: cell * 0.3, class: "human" }, svg);
    const bubble = el("text", { class: "bubble" }, svg);

    Controls(root, data, function (f) {
      const q = f.arm;
      const x = armX(q), y = armY(q);
      arm.setAttribute("x2", x); arm.setAttribute("y2", y);
      hand.setAttribute("cx", x); hand.setAttribute("cy", y);
      hand.setAttribute("r", 6 + 8 * (q[2] + 1) / Hh);  // higher arm: larger disc
      const hx = pad + (f.human[1] + 0.5) * cell, hy = gridY + (f.human[0] + 0.5) * cell;
      human.setAttribute("cx", hx); human.setAttribute("cy", hy);
      const stopped = !!f.stop;
      stop.innerHTML = "";
      if (stopped) {
        el("circle", { cx: hx, cy: hy, r: cell * 0.75, class: "safety" }, stop);
      }
      hand.classList.toggle("stopped", stopped);
      const flags = new Set(String(f.env).split("|")[0].split("+"));
      for (const name in marks) {
        marks[name].classList.toggle("done", name.startsWith("at_") && flags.has(name.slice(3)));
      }
      const words = [];
      if (f.message) words.push("robot: " + f.message);
      if (f.said) words.push("human: " + f.said);
      bubble.textContent = words.join("  ·  ");
      bubble.setAttribute("x", pad); bubble.setAttribute("y", H - 2);
    });
  }

  // Step, play / pause and the belief bars, shared by both views. The clock is task time:
  // a frame lasts data.dt seconds (the task's time step) divided by the chosen speed.
  function Controls(root, data, draw) {
    const info = root.querySelector(".replay-info");
    const bars = root.querySelector(".replay-belief");
    const slider = root.querySelector(".replay-slider");
    const button = root.querySelector(".play");
    slider.max = data.frames.length - 1;
    const rows = data.latent_names.map((n, k) => {
      const row = document.createElement("div");
      row.className = "belief-row";
      row.innerHTML = `<span class="belief-name"></span>` +
        `<span class="belief-track"><span class="belief-bar"></span></span>` +
        `<span class="belief-value"></span>`;
      row.querySelector(".belief-name").textContent = n;
      row.querySelector(".belief-bar").style.background = COLORS[k % COLORS.length];
      bars.appendChild(row);
      return row;
    });

    let t = 0, timer = null;
    function show(i) {
      t = Math.max(0, Math.min(data.frames.length - 1, i));
      const f = data.frames[t];
      draw(f);
      const where = f.human_state === undefined ? "" : `  ·  human at ${f.human_state}`;
      info.textContent = `t = ${f.t} (${f.time_s} s)${where}  ·  human ${f.human_action || "-"}` +
        `  ·  robot ${f.robot_action || "-"}${f.stop ? " (safety stop)" : ""}` +
        `  ·  progress ${f.env}  ·  reward so far ${f.total_reward}` +
        `  ·  true intent ${data.latent_names[f.latent] || "-"}`;
      f.belief.forEach((p, k) => {
        rows[k].querySelector(".belief-bar").style.width = (100 * p).toFixed(1) + "%";
        rows[k].querySelector(".belief-value").textContent = p.toFixed(2);
        rows[k].classList.toggle("truth", k === f.latent);
      });
      slider.value = t;
      root.dataset.t = String(t);
    }
    function stopPlaying() {
      if (timer) clearTimeout(timer);
      timer = null;
      root.dataset.playing = "false";
      button.textContent = "\u25b6 play";
    }
    function tick() {
      if (t >= data.frames.length - 1) { stopPlaying(); return; }
      show(t + 1);
      const speed = Number(root.querySelector(".replay-speed").value || 1);
      timer = setTimeout(tick, 1000 * data.dt / speed);
    }
    function play() {
      if (timer) { stopPlaying(); return; }
      if (t >= data.frames.length - 1) show(0);  // at the end: play again from the start
      root.dataset.playing = "true";
      button.textContent = "\u275a\u275a pause";
      const speed = Number(root.querySelector(".replay-speed").value || 1);
      timer = setTimeout(tick, 1000 * data.dt / speed);
    }
    root.querySelector(".step-back").addEventListener("click", () => show(t - 1));
    root.querySelector(".step-forward").addEventListener("click", () => show(t + 1));
    button.addEventListener("click", play);
    slider.addEventListener("input", () => show(Number(slider.value)));
    show(0);
  }

  document.querySelectorAll(".replay").forEach((root) => {
    const data = JSON.parse(root.querySelector(".replay-data").textContent);
    Replay(root, data);
  });
})();
