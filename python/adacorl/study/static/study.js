// The study page: shows what the server sends and sends the person's inputs. The server
// owns every state; a reload or a reconnect asks it where we are ("hello").
(function () {
  "use strict";
  const token = location.pathname.split("/").pop();
  const $ = (id) => document.getElementById(id);
  const S = { stage: null, kind: null, t: null, layout: null, stepMs: 600, key: null,
              said: null, pending: null, timer: null, ws: null, retry: 250, view: null,
              states: 0 };
  window.__study = S;

  function send(obj) {
    if (S.ws && S.ws.readyState === 1) { S.ws.send(JSON.stringify(obj)); return true; }
    return false;
  }

  function connect() {
    const proto = location.protocol === "https:" ? "wss" : "ws";
    const ws = new WebSocket(`${proto}://${location.host}/ws/${token}`);
    S.ws = ws;
    ws.onopen = () => { S.retry = 250; $("status").textContent = "Connected";
                        document.body.dataset.connected = "yes";
                        send({ type: "hello", stage: 0 }); };
    ws.onmessage = (ev) => onMessage(JSON.parse(ev.data));
    ws.onclose = () => {
      clearTimeout(S.timer); S.timer = null;
      $("status").textContent = "Connection lost; reconnecting…";
      document.body.dataset.connected = "no";
      setTimeout(connect, S.retry); S.retry = Math.min(S.retry * 2, 4000);
    };
  }

  function onMessage(m) {
    if (m.type === "stage") return showStage(m);
    if (m.type === "state") return showState(m);
    if (m.type === "refused") { console.warn("refused:", m.reason); return; }
  }

  // ------------------------------------------------------------------ pages
  function showStage(m) {
    S.stage = m.stage; S.kind = m.kind; clearTimeout(S.timer); S.timer = null;
    document.body.dataset.stage = String(m.stage);
    const c = $("content");
    $("game").hidden = m.kind !== "episode";
    c.hidden = m.kind === "episode";
    c.innerHTML = "";
    document.body.dataset.kind = m.kind;
    if (m.kind === "consent") {
      c.innerHTML = `<h1>Consent</h1><p id="consent-text"></p>
        <button class="primary" id="agree">I agree</button>`;
      $("consent-text").textContent = m.text;
      $("agree").onclick = () => send({ type: "consent", stage: S.stage, agree: true });
    } else if (m.kind === "demographics") {
      c.innerHTML = "<h1>About you</h1>";
      const f = document.createElement("form"); f.id = "form";
      for (const q of m.questions) {
        const p = document.createElement("p");
        p.innerHTML = `<label>${esc(q.text)}<br></label>`;
        let inp;
        if (q.kind === "yes/no") {
          inp = document.createElement("select");
          inp.innerHTML = "<option value=''>choose</option><option>yes</option><option>no</option>";
        } else { inp = document.createElement("input"); inp.type = q.kind === "integer" ? "number" : "text"; }
        inp.name = q.id; inp.id = "d-" + q.id; inp.required = true;
        p.querySelector("label").appendChild(inp); f.appendChild(p);
      }
      f.insertAdjacentHTML("beforeend", "<button class='primary' id='submit'>Continue</button>");
      f.onsubmit = (ev) => {
        ev.preventDefault(); const a = {};
        for (const q of m.questions) {
          const v = f.elements[q.id].value; a[q.id] = q.kind === "integer" ? parseInt(v, 10) : v;
        }
        send({ type: "demographics", stage: S.stage, answers: a });
      };
      c.appendChild(f);
    } else if (m.kind === "likert") {
      c.innerHTML = `<h1>About the robot you just worked with</h1>
        <p>1 = strongly disagree … ${m.scale} = strongly agree</p>`;
      const f = document.createElement("form"); f.id = "form";
      let rows = "";
      for (const it of m.items) {
        rows += `<tr><td class="q">${esc(it.text)}</td>`;
        for (let v = 1; v <= m.scale; v++)
          rows += `<td><input type="radio" name="${it.id}" value="${v}" required aria-label="${v}"></td>`;
        rows += "</tr>";
      }
      let head = "<tr><th></th>"; for (let v = 1; v <= m.scale; v++) head += `<th>${v}</th>`;
      f.innerHTML = `<table class="likert">${head}</tr>${rows}</table>
        <button class="primary" id="submit">Continue</button>`;
      f.onsubmit = (ev) => {
        ev.preventDefault(); const a = {};
        for (const it of m.items) a[it.id] = parseInt(f.elements[it.id].value, 10);
        send({ type: "likert", stage: S.stage, answers: a });
      };
      c.appendChild(f);
    } else if (m.kind === "open") {
      c.innerHTML = "<h1>A few last questions</h1>";
      const f = document.createElement("form"); f.id = "form";
      m.questions.forEach((q, i) => {
        f.insertAdjacentHTML("beforeend", `<p><label>${esc(q)}<br>
          <textarea name="o${i}" id="o${i}" maxlength="1000"></textarea></label></p>`);
      });
      f.insertAdjacentHTML("beforeend", "<button class='primary' id='submit'>Finish</button>");
      f.onsubmit = (ev) => {
        ev.preventDefault(); const a = {};
        m.questions.forEach((q, i) => { a[String(i)] = f.elements["o" + i].value; });
        send({ type: "open", stage: S.stage, answers: a });
      };
      c.appendChild(f);
    } else if (m.kind === "done") {
      c.innerHTML = `<h1 id="thanks">Thank you!</h1><p>Everything you did is saved.
        You may close this window.</p>`;
    } else if (m.kind === "episode") {
      S.layout = m.layout; S.stepMs = m.step_ms;
      $("trial").textContent = m.training ? "Training trial" : `Trial ${m.trial}`;
      $("message").textContent = ""; $("answers").hidden = true;
    }
    $("status").textContent = `Page ${m.stage + 1} of ${m.of}`;
  }

  // ------------------------------------------------------------------ the game
  function showState(m) {
    S.t = m.t; S.view = m; S.states += 1;
    document.body.dataset.t = String(m.t);
    $("step").textContent = `step ${m.t}`;
    $("stop").hidden = !m.stop;
    draw(m);
    if (m.message) {
      $("message").textContent = "Robot: " + m.message.text;
      if ($("speak").checked && window.speechSynthesis)
        window.speechSynthesis.speak(new SpeechSynthesisUtterance(m.message.text));
      if (m.message.ask) showAnswers();
    }
    // A move sent for this step before a reconnect was not committed: send it again.
    if (S.pending && S.pending.t === m.t && S.pending.stage === m.stage) {
      send(S.pending); return;
    }
    S.pending = null;
    clearTimeout(S.timer);
    S.timer = setTimeout(sendMove, S.stepMs);
  }

  function sendMove() {
    S.timer = null;
    const mv = { type: "move", stage: S.stage, t: S.t, action: S.key || "interact",
                 said: S.said };
    S.key = null; S.said = null; $("answers").hidden = true;
    S.pending = mv;
    send(mv);
  }

  function showAnswers() {
    const box = $("answers"); box.innerHTML = ""; box.hidden = false;
    for (const it of S.layout.intents) {
      const b = document.createElement("button");
      b.textContent = `${it.number} (${it.name})`; b.id = "answer-" + it.number;
      b.onclick = () => { S.said = it.intent; box.hidden = true; };
      box.appendChild(b);
    }
  }

  const KEYS = { ArrowUp: "up", ArrowDown: "down", ArrowLeft: "left", ArrowRight: "right",
                 " ": "interact" };
  document.addEventListener("keydown", (ev) => {
    if (S.kind !== "episode") return;
    if (KEYS[ev.key]) { S.key = KEYS[ev.key]; ev.preventDefault(); return; }
    const n = parseInt(ev.key, 10);
    if (!$("answers").hidden && n >= 1 && n <= S.layout.intents.length) {
      S.said = n - 1; $("answers").hidden = true;
    }
  });

  function draw(m) {
    const cv = $("board"), g = cv.getContext("2d"), L = S.layout;
    const W = cv.width, top = 120, cell = Math.min((W - 40) / L.cols, (cv.height - top - 10) / L.rows);
    const x0 = (W - cell * L.cols) / 2;
    g.clearRect(0, 0, W, cv.height);
    // The table along the first row, the robot's base behind it.
    g.fillStyle = "#d7ccc8"; g.fillRect(x0, 55, cell * L.cols, 55);
    g.fillStyle = "#555"; g.fillRect(W / 2 - 20, 5, 40, 22);
    g.font = "12px sans-serif"; g.fillStyle = "#fff"; g.fillText("robot", W / 2 - 15, 20);
    for (let k = 0; k < L.cups; k++) {
      const cx = x0 + cell * (k + 0.5), full = m.filled.includes("cup" + (k + 1));
      g.fillStyle = full ? "#f9a825" : "#eee"; g.strokeStyle = "#333";
      g.fillRect(cx - 10, 70, 20, 26); g.strokeRect(cx - 10, 70, 20, 26);
      g.fillStyle = "#333"; g.fillText("cup " + (k + 1), cx - 16, 108);
    }
    for (let r = 0; r < L.rows; r++) for (let c = 0; c < L.cols; c++) {
      g.strokeStyle = "#ccc"; g.strokeRect(x0 + c * cell, top + r * cell, cell, cell);
    }
    for (const lm of L.landmarks) {
      const cx = x0 + (lm.col + 0.5) * cell, cy = top + (lm.row + 0.5) * cell;
      g.fillStyle = "#e8f5e9"; g.fillRect(x0 + lm.col * cell + 2, top + lm.row * cell + 2, cell - 4, cell - 4);
      const lx = x0 + lm.col * cell + 8, ly = top + lm.row * cell + 24;
      g.fillStyle = "#2e7d32"; g.font = "bold 20px sans-serif"; g.fillText(String(lm.number), lx, ly);
      g.font = "11px sans-serif"; g.fillText(lm.name, lx, top + (lm.row + 1) * cell - 8);
    }
    const [hr, hc] = m.human;
    g.fillStyle = "#1565c0"; g.beginPath();
    g.arc(x0 + (hc + 0.6) * cell, top + (hr + 0.5) * cell, cell * 0.2, 0, 2 * Math.PI); g.fill();
    // The arm: yaw sweeps the table, reach brings it toward the person, low is red.
    const ax = x0 + m.arm.yaw * cell * L.cols, ay = 30 + m.arm.reach * 90;
    g.strokeStyle = m.arm.height < 0.34 && m.arm.reach > 0.5 ? "#c62828" : "#616161";
    g.lineWidth = 8; g.beginPath(); g.moveTo(W / 2, 26); g.lineTo(ax, ay); g.stroke();
    g.lineWidth = 1; g.fillStyle = "#212121"; g.beginPath(); g.arc(ax, ay, 7, 0, 2 * Math.PI); g.fill();
    if (m.arm.busy) { g.font = "12px sans-serif"; g.fillText(m.arm.busy.replace("_", " "), ax + 10, ay); }
    g.font = "12px sans-serif"; g.fillStyle = "#333"; g.fillText(m.status.join("  "), 8, 45);
  }

  function esc(s) { const d = document.createElement("div"); d.textContent = s; return d.innerHTML; }
  connect();
})();
